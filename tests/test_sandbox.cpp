// The decoder sandbox (io/sandbox.hpp): what a decoder returns comes back byte for byte, what
// it throws comes back as the same type and message, and a decoder that crashes, allocates
// past the limit or runs past the time limit becomes an InputError naming the file, with the
// calling process unharmed.
#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <thread>
#include <vector>

#include "probeplace/io/sandbox.hpp"

using namespace probeplace;

namespace {
std::string message_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const InputError& e) {
        return e.what();
    }
    return "";
}
}  // namespace

TEST(Sandbox, ResultsAndRefusalsComeBackUnchanged) {
    std::string big(3'000'000, '\0');  // past a pipe's buffer
    for (std::size_t i = 0; i < big.size(); ++i) big[i] = static_cast<char>(i * 2654435761u >> 13);
    EXPECT_EQ(decode_isolated("f.bin", "Test", {}, [&] { return big; }), big);
    detail::ByteWriter w;
    w.text("sh2");
    w.values(std::vector<float>{1.5f, -2.0f});
    w.value(std::uint64_t(7));
    const std::string bytes = decode_isolated("f.bin", "Test", {}, [&] { return w.take(); });
    detail::ByteReader r(bytes);
    EXPECT_EQ(r.text(), "sh2");
    EXPECT_EQ(r.values<float>(), (std::vector<float>{1.5f, -2.0f}));
    EXPECT_EQ(r.value<std::uint64_t>(), 7u);
    EXPECT_THROW(r.value<std::uint64_t>(), std::logic_error);
    EXPECT_THROW(decode_isolated("f.bin", "Test", {}, []() -> std::string { throw FileError("f.bin: cannot open"); }), FileError);
    EXPECT_EQ(message_of([] { decode_isolated("f.bin", "Test", {}, []() -> std::string { throw InputError("f.bin:3: bad"); }); }),
              "f.bin:3: bad");
    EXPECT_NE(message_of([] { decode_isolated("f.bin", "Test", {}, []() -> std::string { throw std::runtime_error("zlib"); }); })
                  .find("f.bin: Test cannot decode this file: zlib"),
              std::string::npos);
}

TEST(Sandbox, ACrashOrAHangOfTheDecoderIsARefusal) {
    const std::string crash = message_of([] {
        decode_isolated("crash.vdb", "OpenVDB", {}, []() -> std::string {
            std::raise(SIGSEGV);
            return "";
        });
    });
    // Signal 11, or 6 under AddressSanitizer (its handler reports the SEGV, then aborts).
    EXPECT_NE(crash.find("crash.vdb: OpenVDB crashed decoding this file (signal "), std::string::npos) << crash;
    DecodeLimits quick;
    quick.seconds = 0.5;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string hang = message_of([&] {
        decode_isolated("hang.off", "OpenMesh", quick, []() -> std::string {
            for (;;) std::this_thread::sleep_for(std::chrono::milliseconds(10));
        });
    });
    EXPECT_NE(hang.find("hang.off: OpenMesh did not finish decoding this file within 0.5 s"), std::string::npos) << hang;
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 20.0);
    // In-process (isolate off), a refusal still names the file.
    DecodeLimits here;
    here.isolate = false;
    EXPECT_NE(message_of([&] { decode_isolated("x.ply", "OpenMesh", here, []() -> std::string { throw std::bad_alloc(); }); })
                  .find("x.ply: OpenMesh ran out of memory"),
              std::string::npos);
}

TEST(Sandbox, AnAllocationPastTheLimitIsARefusal) {
    DecodeLimits small;
    small.memory_bytes = 64u << 20;
    // A single huge request (what a damaged size field asks for), then a slow growth of
    // touched memory past the limit.
    const std::string huge = message_of([&] {
        decode_isolated("huge.vdb", "OpenVDB", small, []() -> std::string {
            std::vector<char> v(std::size_t(1) << 42, 1);
            return std::string(v.begin(), v.begin() + 1);
        });
    });
    EXPECT_NE(huge.find("huge.vdb: OpenVDB"), std::string::npos) << huge;
    if (!detail::kAddressSpaceLimitWorks) GTEST_SKIP() << "address-space limits do not apply under sanitizers";
    EXPECT_NE(huge.find("needs more than 64 MB of memory"), std::string::npos) << huge;
    const std::string growth = message_of([&] {
        decode_isolated("grow.obj", "OpenMesh", small, []() -> std::string {
            std::vector<std::vector<char>> blocks;
            for (int i = 0; i < 1000; ++i) blocks.emplace_back(std::size_t(1) << 20, char(i));
            return std::to_string(blocks.size());
        });
    });
    EXPECT_NE(growth.find("grow.obj: OpenMesh needs more than 64 MB of memory"), std::string::npos) << growth;
}
