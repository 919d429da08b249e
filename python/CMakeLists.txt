# The Python package `cas`: the compiled extension _cas and the pure-Python
# package around it, laid out in ${CMAKE_CURRENT_BINARY_DIR} (build/python)
# so that PYTHONPATH=build/python imports it, and installed into the
# interpreter's site-packages by `cmake --install`.
pybind11_add_module(_cas MODULE NO_EXTRAS src/module.cpp src/channel.cpp)
target_link_libraries(_cas PRIVATE cas_simulation cas_common cas_version nlohmann_json::nlohmann_json)
set_target_properties(_cas PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/cas)

set(CAS_PYTHON_FILES cas/__init__.py cas/_scenario.py cas/_run.py cas/_study.py cas/channel.py cas/_cas.pyi
                     cas/py.typed)
foreach(f IN LISTS CAS_PYTHON_FILES)
  configure_file(${f} ${CMAKE_CURRENT_BINARY_DIR}/${f} COPYONLY)
endforeach()
configure_file(cas/_version.py.in ${CMAKE_CURRENT_BINARY_DIR}/cas/_version.py @ONLY)

# Where `cmake --install` puts the package: the interpreter's own folder for
# installed packages (Debian: /usr/local/lib/python3.X/dist-packages, on the
# sys.path of /usr/bin/python3), relative to the prefix when it lies under it,
# so that `cmake --install build --prefix DIR` puts it under DIR.
if(NOT DEFINED CAS_PYTHON_INSTALL_DIR)
  execute_process(COMMAND ${Python_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib'))"
                  OUTPUT_VARIABLE _cas_site OUTPUT_STRIP_TRAILING_WHITESPACE)
  string(FIND "${_cas_site}" "${CMAKE_INSTALL_PREFIX}/" _cas_at)
  if(_cas_at EQUAL 0)
    file(RELATIVE_PATH _cas_site "${CMAKE_INSTALL_PREFIX}" "${_cas_site}")
  else()
    set(_cas_site lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/site-packages)
  endif()
  set(CAS_PYTHON_INSTALL_DIR ${_cas_site} CACHE PATH "Where cmake --install puts the Python package cas")
endif()
install(TARGETS _cas LIBRARY DESTINATION ${CAS_PYTHON_INSTALL_DIR}/cas)
foreach(f IN LISTS CAS_PYTHON_FILES)
  install(FILES ${f} DESTINATION ${CAS_PYTHON_INSTALL_DIR}/cas)
endforeach()
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/cas/_version.py DESTINATION ${CAS_PYTHON_INSTALL_DIR}/cas)

if(CAS_BUILD_TESTS)
  # pytest (Debian's python3-pytest), label `python`: tests/ beside this file.
  add_test(NAME python_tests
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  # RUN_SERIAL: the GIL test times two threads against one.
  set_tests_properties(python_tests PROPERTIES LABELS python TIMEOUT 900 RUN_SERIAL TRUE
    ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};CAS_SIM=$<TARGET_FILE:cas_sim>;CAS_CHANNEL=$<TARGET_FILE:cas_channel>;CAS_SOURCE_DIR=${PROJECT_SOURCE_DIR};CAS_BUILD_DIR=${CMAKE_BINARY_DIR}")
endif()
