# The Python module (VDBC_PYTHON, on by default): built when Python 3 with its headers and
# NumPy (Debian python3-dev, python3-numpy) and pybind11 (pybind11-dev) are found; otherwise
# skipped with a message, and the rest builds as before. Its test needs the tools too. Sets
# VDBC_PYTHON_ENABLED. Debian's interpreter is preferred to one earlier on PATH (pyenv), whose
# packages (numpy, pytest) are not Debian's: -DPython3_EXECUTABLE=... chooses another.
set(VDBC_PYTHON_ENABLED OFF)
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
if(VDBC_PYTHON AND VDBC_SANITIZE)
  # a sanitized shared object cannot be loaded by an interpreter without the sanitizer runtime
  message(STATUS "vdbcompare Python module skipped: not built with VDBC_SANITIZE")
elseif(VDBC_PYTHON)
  find_package(Python3 COMPONENTS Interpreter Development.Module NumPy QUIET)
  if(Python3_FOUND)
    set(PYBIND11_FINDPYTHON ON)
    find_package(pybind11 2.6 CONFIG QUIET)
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    set(VDBC_PYTHON_ENABLED ON)
    message(STATUS "vdbcompare Python module: Python ${Python3_VERSION}, pybind11 ${pybind11_VERSION}")
  else()
    message(STATUS "vdbcompare Python module skipped: needs python3-dev, python3-numpy and pybind11-dev (VDBC_PYTHON=OFF silences this)")
  endif()
endif()
