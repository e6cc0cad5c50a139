# Warning and sanitizer flags for project targets only (pbrt_warnings pattern). OpenVDB and the
# other dependencies are system includes, so their headers stay quiet.
add_library(vdbc_warnings INTERFACE)
target_compile_options(vdbc_warnings INTERFACE -Wall -Wextra -Wno-unused-parameter)
if(VDBC_STRICT_WARNINGS)
  target_compile_options(vdbc_warnings INTERFACE -Werror)
endif()

add_library(vdbc_sanitize INTERFACE)
if(VDBC_SANITIZE)
  target_compile_options(vdbc_sanitize INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                                 -fno-sanitize-recover=undefined)
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    # Known false positives in dependencies' headers (the file says which and why)
    target_compile_options(vdbc_sanitize INTERFACE
                           -fsanitize-ignorelist=${PROJECT_SOURCE_DIR}/cmake/ubsan_ignorelist.txt)
  endif()
  target_link_options(vdbc_sanitize INTERFACE -fsanitize=address,undefined)
endif()
if(VDBC_FUZZ)
  # Coverage for libFuzzer in every project object; the fuzz targets add its main
  target_compile_options(vdbc_sanitize INTERFACE -fsanitize=fuzzer-no-link)
endif()
