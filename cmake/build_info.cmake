# Writes OUT (a C++ file, from TEMPLATE, default SOURCE_DIR/lib/util/git_commit.cpp.in) with the
# git commit of SOURCE_DIR: the 12-digit hash, "-dirty" when tracked files differ from it, or
# "unknown" when SOURCE_DIR is not the top of a git checkout (a tarball, or a folder inside
# someone else's repository). Run at configure time and before every build (the
# silk_build_info_check target of cmake/build_info_library.cmake); OUT is rewritten only when
# its text changes. Usage: cmake -DSOURCE_DIR=.. -DOUT=.. [-DTEMPLATE=..] -P build_info.cmake
if(NOT TEMPLATE)
  set(TEMPLATE ${SOURCE_DIR}/lib/util/git_commit.cpp.in)
endif()
set(SILK_GIT_COMMIT unknown)
find_program(SILK_GIT git)
if(SILK_GIT)
  execute_process(COMMAND ${SILK_GIT} -C ${SOURCE_DIR} rev-parse --show-toplevel
                  OUTPUT_VARIABLE top RESULT_VARIABLE top_rc ERROR_QUIET
                  OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(top_rc EQUAL 0)
    file(REAL_PATH "${top}" top)
    file(REAL_PATH "${SOURCE_DIR}" source)
  endif()
  if(top_rc EQUAL 0 AND top STREQUAL source)
    execute_process(COMMAND ${SILK_GIT} -C ${SOURCE_DIR} rev-parse --short=12 HEAD
                    OUTPUT_VARIABLE hash RESULT_VARIABLE hash_rc ERROR_QUIET
                    OUTPUT_STRIP_TRAILING_WHITESPACE)
    if(hash_rc EQUAL 0 AND NOT hash STREQUAL "")
      set(SILK_GIT_COMMIT ${hash})
      # --no-optional-locks: never take the index lock a concurrent git command may need.
      execute_process(COMMAND ${SILK_GIT} --no-optional-locks -C ${SOURCE_DIR} status
                              --porcelain --untracked-files=no
                      OUTPUT_VARIABLE changes RESULT_VARIABLE status_rc ERROR_QUIET
                      OUTPUT_STRIP_TRAILING_WHITESPACE)
      if(NOT status_rc EQUAL 0 OR NOT changes STREQUAL "")
        set(SILK_GIT_COMMIT ${hash}-dirty)
      endif()
    endif()
  endif()
endif()
configure_file(${TEMPLATE} ${OUT} @ONLY)
