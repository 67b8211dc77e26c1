# Compiles SOURCE and lists every header it includes (g++ -H). Fails when any header comes from
# outside probeplace's include/, GLM, or the C/C++ standard libraries; with PROBEPLACE_ALLOWED
# (a regular expression of paths under include/probeplace/), also when one of our headers does
# not match it.
execute_process(COMMAND ${CXX} -std=c++17 -fsyntax-only -H -I${INCLUDE} ${SOURCE}
                RESULT_VARIABLE result ERROR_VARIABLE headers OUTPUT_QUIET)
if(NOT result EQUAL 0)
  message(FATAL_ERROR "core_only.cpp does not compile:\n${headers}")
endif()
string(REPLACE "\n" ";" lines "${headers}")
set(count 0)
foreach(line IN LISTS lines)
  if(NOT line MATCHES "^\\.+ (.*)$")
    continue()
  endif()
  set(path "${CMAKE_MATCH_1}")
  math(EXPR count "${count} + 1")
  if(DEFINED PROBEPLACE_ALLOWED AND path MATCHES "^${INCLUDE}/probeplace/(.*)$"
     AND NOT CMAKE_MATCH_1 MATCHES "^(${PROBEPLACE_ALLOWED})$")
    message(FATAL_ERROR "${SOURCE} pulls in probeplace/${CMAKE_MATCH_1}, outside ${PROBEPLACE_ALLOWED}")
  endif()
  if(path MATCHES "^${INCLUDE}/probeplace/" OR path MATCHES "/glm/" OR path MATCHES "/c\\+\\+/"
     OR path MATCHES "^/usr/include/[^/]+\\.h$" OR path MATCHES "^/usr/include/(x86_64|aarch64)[^/]*/"
     OR path MATCHES "^/usr/include/(sys|bits|linux|asm|asm-generic|gnu)/"
     OR path MATCHES "/lib/gcc/")
    continue()
  endif()
  message(FATAL_ERROR "${SOURCE} pulls in a header outside GLM and the standard library: ${path}")
endforeach()
if(count LESS 20)
  message(FATAL_ERROR "g++ -H listed only ${count} headers; the check did not run")
endif()
message(STATUS "${SOURCE}: ${count} headers, all from probeplace, GLM or the standard library")
