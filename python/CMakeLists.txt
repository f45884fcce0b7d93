# The Python module and the plotting package, built only when pybind11 is
# found. Debian's python3-numpy / -matplotlib / pybind11-dev belong to
# /usr/bin/python3, so that interpreter is preferred over others on PATH.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
if(Python3_FOUND)
  find_package(pybind11 CONFIG)
endif()
if(NOT pybind11_FOUND)
  message(STATUS "pybind11 not found: the Python module and `ipwalk plot` are not built")
  return()
endif()

# build/python/ipwalk/: the package's .py files next to the extension, so that
# PYTHONPATH=build/python makes `import ipwalk` work.
set(IPWALK_PY_DIR ${CMAKE_BINARY_DIR}/python/ipwalk)
# NO_EXTRAS: no link-time optimisation (slow to link, nothing to gain in a thin layer).
pybind11_add_module(_ipwalk NO_EXTRAS ipwalk_py.cpp)
# The static library goes into a shared module.
set_target_properties(ipwalk_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(_ipwalk PRIVATE ipwalk_core nlohmann_json::nlohmann_json)
target_compile_options(_ipwalk PRIVATE -Wall -Wextra)
set_target_properties(_ipwalk PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${IPWALK_PY_DIR})

file(GLOB IPWALK_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ipwalk/*.py)
set(IPWALK_PY_COPIES)
foreach(source IN LISTS IPWALK_PY_SOURCES)
  get_filename_component(name ${source} NAME)
  add_custom_command(OUTPUT ${IPWALK_PY_DIR}/${name} COMMAND ${CMAKE_COMMAND} -E copy ${source} ${IPWALK_PY_DIR}/${name}
                     DEPENDS ${source} COMMENT "python/ipwalk/${name}")
  list(APPEND IPWALK_PY_COPIES ${IPWALK_PY_DIR}/${name})
endforeach()
add_custom_target(ipwalk_python ALL DEPENDS ${IPWALK_PY_COPIES} _ipwalk)

# `ipwalk plot` runs this interpreter on this package.
target_compile_definitions(ipwalk PRIVATE IPWALK_PYTHON="${Python3_EXECUTABLE}"
                                          IPWALK_PYTHONPATH="${CMAKE_BINARY_DIR}/python")
add_dependencies(ipwalk ipwalk_python)

# Under the install prefix, as Debian lays out /usr (a review found the
# module installed into the system's site-packages whatever the prefix).
set(IPWALK_INSTALL_PYTHONDIR "lib/python3/dist-packages" CACHE STRING
    "where the Python module is installed, relative to the install prefix")
install(TARGETS _ipwalk LIBRARY DESTINATION ${IPWALK_INSTALL_PYTHONDIR}/ipwalk)
install(FILES ${IPWALK_PY_SOURCES} DESTINATION ${IPWALK_INSTALL_PYTHONDIR}/ipwalk)

# A module built with the sanitizers cannot load into an uninstrumented
# python3 (the ASan runtime must come first): the Python tests run in the
# default build only.
string(FIND "${CMAKE_CXX_FLAGS}" "-fsanitize" IPWALK_SANITIZED)
if(IPWALK_BUILD_TESTS AND IPWALK_SANITIZED EQUAL -1)
  # `pip install .` into a fresh venv (reusing this build), then the Python tests against
  # the installed package; `ipwalk plot` (the CLI) runs the build tree's package.
  set(IPWALK_VENV ${CMAKE_BINARY_DIR}/python-venv)
  add_test(NAME python_install
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/python/pip_install.sh ${Python3_EXECUTABLE} ${CMAKE_BINARY_DIR}
                   ${PROJECT_SOURCE_DIR} ${IPWALK_VENV})
  set_tests_properties(python_install PROPERTIES FIXTURES_SETUP python_venv LABELS python TIMEOUT 600)
  set(IPWALK_PY_ENV "MPLBACKEND=Agg;PYTHONDONTWRITEBYTECODE=1;IPWALK_CLI=$<TARGET_FILE:ipwalk>;IPWALK_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  foreach(name binding plot api figures cli_usage docs)
    # Not run from here: `python -m` puts the working folder, build/python (the build tree's
    # package), first on sys.path.
    add_test(NAME python_${name}
             COMMAND ${IPWALK_VENV}/bin/python -m pytest -q -p no:cacheprovider
                     ${PROJECT_SOURCE_DIR}/tests/python/test_${name}.py
             WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/tests/python)
    set_tests_properties(python_${name} PROPERTIES FIXTURES_REQUIRED python_venv LABELS python
      ENVIRONMENT "${IPWALK_PY_ENV};IPWALK_EXPECT_INSTALLED=${IPWALK_VENV}")
  endforeach()
  # tools/run.sh on a robot of one's own (speed_max 2.0: the family's targets from the config).
  add_test(NAME run_sh_my_robot COMMAND bash ${PROJECT_SOURCE_DIR}/tests/run_sh_my_robot.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(run_sh_my_robot PROPERTIES TIMEOUT 600 PASS_REGULAR_EXPRESSION "run.sh my-robot.yaml: passed")
  add_test(NAME python_cli_plot
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python/test_cli_plot.py)
  set_tests_properties(python_cli_plot PROPERTIES LABELS python
    ENVIRONMENT "${IPWALK_PY_ENV};PYTHONPATH=${CMAKE_BINARY_DIR}/python")
endif()
