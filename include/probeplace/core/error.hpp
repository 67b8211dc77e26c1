/// @file
/// @brief Exceptions thrown at probeplace's I/O and library boundaries.
#pragma once

#include <stdexcept>
#include <string>

namespace probeplace {

/// Base of every exception probeplace throws. Messages name the file, field and value involved.
class Error : public std::runtime_error {
public:
    explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// Input data that violates a documented precondition (duplicate points, NaN, bad lengths...).
class InputError : public Error {
public:
    explicit InputError(const std::string& message) : Error(message) {}
};

/// A file that cannot be read, parsed or written.
class FileError : public Error {
public:
    explicit FileError(const std::string& message) : Error(message) {}
};

/// An operation stopped by the caller's cancellation callback.
class Cancelled : public Error {
public:
    Cancelled() : Error("operation cancelled") {}
};

} // namespace probeplace
