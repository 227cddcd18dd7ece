cmake_minimum_required(VERSION 3.18)
project(rockfill VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(ROCKFILL_BUILD_TESTS "Build the C++ tests (GoogleTest)" ON)
option(ROCKFILL_BUILD_PYTHON "Build the Python module" ON)

# Debian's Python 3.11, the one YADE uses; never the first python3 on PATH.
set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python used for the module")
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED)

# Our own targets build warning-free; third-party headers (Boost, Python, GoogleTest) come in
# as system headers and are not held to it.
set(ROCKFILL_WARNINGS -Wall -Wextra -Werror)

# The layers, each looking only down (core <- dem <- protocol <- py; tests/check_layering.cmake).
# Object libraries: every object file is linked into the module and the tests, so the engine and
# model registrations (static initializers, EngineRegistry.hpp, SceneModel.hpp) always run.
set(ROCKFILL_LAYERS core dem protocol)
foreach(layer IN LISTS ROCKFILL_LAYERS)
  file(GLOB sources CONFIGURE_DEPENDS pkg/${layer}/*.cpp)
  add_library(rockfill_${layer} OBJECT ${sources})
  target_include_directories(rockfill_${layer} PUBLIC ${CMAKE_SOURCE_DIR}/pkg)
  target_link_libraries(rockfill_${layer} PUBLIC OpenMP::OpenMP_CXX Eigen3::Eigen)
  target_compile_options(rockfill_${layer} PRIVATE ${ROCKFILL_WARNINGS})
endforeach()
list(TRANSFORM ROCKFILL_LAYERS PREPEND rockfill_ OUTPUT_VARIABLE ROCKFILL_LIBRARIES)

if(ROCKFILL_BUILD_PYTHON)
  find_package(Python3 3.11 EXACT REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(Boost 1.74 REQUIRED COMPONENTS python${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR})
  file(GLOB ROCKFILL_PY_SOURCES CONFIGURE_DEPENDS pkg/py/*.cpp)
  Python3_add_library(_rockfill MODULE ${ROCKFILL_PY_SOURCES})
  target_compile_options(_rockfill PRIVATE ${ROCKFILL_WARNINGS})
  target_link_libraries(_rockfill PRIVATE ${ROCKFILL_LIBRARIES} Boost::python${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR})
  # Built into the build tree; the checkout's package finds it there (rockfill/__init__.py), and
  # `cmake --install` puts the package and the module into Debian's dist-packages.
  set_target_properties(_rockfill PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/rockfill)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib'))"
                  OUTPUT_VARIABLE ROCKFILL_DEFAULT_PYTHON_DIR OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(ROCKFILL_PYTHON_DIR ${ROCKFILL_DEFAULT_PYTHON_DIR} CACHE PATH "Where cmake --install puts the rockfill package")
  install(DIRECTORY scripts/rockfill DESTINATION ${ROCKFILL_PYTHON_DIR}
          PATTERN __pycache__ EXCLUDE PATTERN "*.so" EXCLUDE PATTERN "_installed.py" EXCLUDE)
  install(TARGETS _rockfill LIBRARY DESTINATION ${ROCKFILL_PYTHON_DIR}/rockfill)
  # The installed copy reads its data, scripts and version from the checkout it came from.
  install(CODE "file(WRITE \"\$ENV{DESTDIR}${ROCKFILL_PYTHON_DIR}/rockfill/_installed.py\"
    \"# Written by cmake --install: the checkout this copy was installed from.\\nCHECKOUT = '${CMAKE_SOURCE_DIR}'\\n\")")
endif()

if(ROCKFILL_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB ROCKFILL_CPP_TESTS CONFIGURE_DEPENDS tests/cpp/*.cpp)
  add_executable(rockfill_tests ${ROCKFILL_CPP_TESTS})
  target_compile_options(rockfill_tests PRIVATE ${ROCKFILL_WARNINGS})
  target_link_libraries(rockfill_tests PRIVATE ${ROCKFILL_LIBRARIES} GTest::gtest GTest::gtest_main)
  include(GoogleTest)
  gtest_discover_tests(rockfill_tests DISCOVERY_TIMEOUT 60)
  # No file of a layer includes one above it.
  add_test(NAME Layering COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_SOURCE_DIR}/pkg -P ${CMAKE_SOURCE_DIR}/tests/check_layering.cmake)
endif()
