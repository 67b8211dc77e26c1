# Installs probeplace into a temporary prefix, then configures, builds and runs the consumer
# project against it with find_package(probeplace CONFIG REQUIRED).
file(REMOVE_RECURSE ${WORK})
set(prefix ${WORK}/prefix)
macro(step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "step failed (${rc}): ${ARGN}")
  endif()
endmacro()
step(${CMAKE_COMMAND} -S ${SOURCE} -B ${WORK}/probeplace -G ${GENERATOR} -DCMAKE_INSTALL_PREFIX=${prefix}
     -DPROBEPLACE_BUILD_TESTS=OFF -DPROBEPLACE_BUILD_EXAMPLES=OFF -DPROBEPLACE_BUILD_BENCHMARKS=OFF)
step(${CMAKE_COMMAND} --install ${WORK}/probeplace)
step(${CMAKE_COMMAND} -S ${SOURCE}/tests/consumer -B ${WORK}/app -G ${GENERATOR} -DCMAKE_PREFIX_PATH=${prefix})
step(${CMAKE_COMMAND} --build ${WORK}/app)
step(${WORK}/app/app)
