# silk_add_build_info_library(NAME LIBRARY): the git commit of the build (SilkGitCommit(),
# lib/util/build_info.h; docs/building.md, "Version") in every program that links LIBRARY,
# without the commit ever being the reason a program is linked again.
#
# NAME is a static library of one generated file, NAME_dir/git_commit.cpp (cmake/build_info.cmake,
# from lib/util/git_commit.cpp.in), which the target NAME_check rewrites before every build when
# the commit or its "-dirty" changed. Every program that links LIBRARY gets NAME's object as a
# link flag: built before the program's link (LIBRARY depends on NAME), but not an input of the
# link. So a commit, or an edit of a tracked file that no program is built from (a document),
# recompiles that one file and relinks nothing, not even under running tests; a program linked
# for a reason of its own (its code changed) takes the commit of that build. A program whose
# code is that of a commit reports it, with "-dirty" when a tracked file differed at its link.
function(silk_add_build_info_library name library)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${name}_dir/git_commit.cpp)
  set(args -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${out})
  set(script ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/build_info.cmake)
  execute_process(COMMAND ${CMAKE_COMMAND} ${args} -P ${script} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${script} failed (${rc})")
  endif()
  add_custom_target(${name}_check
    COMMAND ${CMAKE_COMMAND} ${args} -P ${script}
    BYPRODUCTS ${out}
    COMMENT "Checking the git commit for the build info"
    VERBATIM)
  add_library(${name} STATIC ${out})
  add_dependencies(${name} ${name}_check)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  add_dependencies(${library} ${name})
  target_link_options(${library} INTERFACE $<BUILD_INTERFACE:$<TARGET_OBJECTS:${name}>>)
endfunction()
