# ftc.cmake: generated/<robot>/ as a static library target, for CMake firmware projects.
#
#   include(path/to/ftc.cmake)
#   ftc_add_robot(ed7220c ${CMAKE_CURRENT_SOURCE_DIR}/generated/ed7220c FLOAT)
#   target_link_libraries(servo_app PRIVATE ed7220c)
#
# ftc_add_robot(<target> <generated dir> [FLOAT])
#   <target>         the library target to create
#   <generated dir>  the generated/<robot>/ folder; <robot> is its last component
#   FLOAT            casadi_real = float (default double).  The definition is PUBLIC, like the
#                    include directory, so every target linking the library sees the same type.
# The model C is one translation unit per function, <robot>_<function>.c; every <robot>_*.c
# except <robot>_sim.c (host simulation loops) is compiled.  Works with any
# toolchain file (host gcc/clang, arm-none-eabi-gcc, ...); links libm where there is one.
function(ftc_add_robot target gen_dir)
  cmake_parse_arguments(FTC "FLOAT" "" "" ${ARGN})
  get_filename_component(gen_dir "${gen_dir}" ABSOLUTE)
  get_filename_component(robot "${gen_dir}" NAME)
  file(GLOB sources "${gen_dir}/${robot}_*.c")
  list(FILTER sources EXCLUDE REGEX "_sim\\.c$")
  if(NOT sources)
    message(FATAL_ERROR "ftc_add_robot: no ${gen_dir}/${robot}_*.c (run `make codegen`)")
  endif()
  add_library(${target} STATIC ${sources})
  target_include_directories(${target} PUBLIC "${gen_dir}")
  if(FTC_FLOAT)
    target_compile_definitions(${target} PUBLIC casadi_real=float)
  endif()
  set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wno-unused-parameter)   # CasADi's boilerplate
  endif()
  if(NOT WIN32)
    target_link_libraries(${target} PUBLIC m)
  endif()
endfunction()
