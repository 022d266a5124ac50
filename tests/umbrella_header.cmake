# ctest driver: supsafe/supsafe.hpp includes every public header (cpp/include/supsafe/*.hpp; the
# detail/ folder is not API). Invoked with -DSOURCE_DIR.
set(dir "${SOURCE_DIR}/cpp/include/supsafe")
file(READ "${dir}/supsafe.hpp" umbrella)
file(GLOB headers RELATIVE "${dir}" "${dir}/*.hpp")
set(missing "")
foreach(h IN LISTS headers)
  if(NOT h STREQUAL "supsafe.hpp" AND NOT umbrella MATCHES "#include \"supsafe/${h}\"")
    list(APPEND missing "${h}")
  endif()
endforeach()
if(missing)
  message(FATAL_ERROR "supsafe/supsafe.hpp does not include: ${missing}")
endif()
