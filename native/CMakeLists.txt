# ccbf_manip_native: the compiled Coal reader of ccbf_manip, one Python extension module.
#
# Built by scikit-build-core (pyproject.toml next to this file) against the libpinocchio,
# libcoal and cmeel-boost wheels of the build environment: their CMake packages live in the
# `cmeel.prefix` directory of that environment's site-packages. Compile definitions, include
# directories and libraries all come from the exported targets (pinocchio::pinocchio_collision
# carries coal::coal, Eigen and Boost), never from a hand-kept list.
cmake_minimum_required(VERSION 3.22)
project(ccbf_manip_native LANGUAGES CXX)

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)

# The cmeel prefix(es) of the build environment (`python -m cmeel cmake` is cmeel's own answer
# to "what goes on CMAKE_PREFIX_PATH").
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE CMEEL_PREFIX_PATH
  OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE CMEEL_RESULT)
if(NOT CMEEL_RESULT EQUAL 0 OR CMEEL_PREFIX_PATH STREQUAL "")
  message(FATAL_ERROR "`${Python_EXECUTABLE} -m cmeel cmake` found no cmeel prefix: "
                      "are libpinocchio, libcoal and cmeel-boost installed in the build environment?")
endif()
string(REPLACE ":" ";" CMEEL_PREFIX_PATH "${CMEEL_PREFIX_PATH}")
list(PREPEND CMAKE_PREFIX_PATH ${CMEEL_PREFIX_PATH})
message(STATUS "cmeel prefix: ${CMEEL_PREFIX_PATH}")

# Boost.Python first, from Boost's own CMake package: pinocchioConfig.cmake then asks CMake's
# FindBoost for filesystem/serialization, which sets Boost_USE_DEBUG_RUNTIME=TRUE, and with that
# BoostConfig.cmake rejects cmeel's release-runtime libboost_python.
set(Boost_NO_WARN_NEW_VERSIONS ON)  # CMake's FindBoost predates Boost 1.90; the targets are Boost's
set(BOOST_PYTHON_COMPONENT "python${Python_VERSION_MAJOR}${Python_VERSION_MINOR}")
find_package(Boost CONFIG REQUIRED COMPONENTS ${BOOST_PYTHON_COMPONENT})
find_package(pinocchio CONFIG REQUIRED)
find_package(coal CONFIG REQUIRED)
message(STATUS "building against pinocchio ${pinocchio_VERSION}, coal ${coal_VERSION}, boost ${Boost_VERSION}")

python_add_library(ccbf_manip_native MODULE WITH_SOABI coal_reader.cpp cloud_search.cpp fold.cpp voxels.cpp)
target_compile_features(ccbf_manip_native PRIVATE cxx_std_17)
target_link_libraries(ccbf_manip_native PRIVATE pinocchio::pinocchio_collision coal::coal
                                                Boost::${BOOST_PYTHON_COMPONENT})
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  # Boost.Python and Pinocchio headers use deprecated std/Eigen pieces; not ours to fix
  target_compile_options(ccbf_manip_native PRIVATE -Wno-deprecated-declarations)
endif()

# Installed at the top of site-packages, beside the `cmeel.prefix` directory whose lib/ holds
# libpinocchio*, libcoal and libboost_python*: find them there (relative, so the wheel is
# relocatable). `import pinocchio` loads the same libraries first anyway.
if(APPLE)
  set(CCBF_RPATH "@loader_path/cmeel.prefix/lib")
else()
  set(CCBF_RPATH "$ORIGIN/cmeel.prefix/lib")
endif()
set_target_properties(ccbf_manip_native PROPERTIES INSTALL_RPATH "${CCBF_RPATH}" BUILD_WITH_INSTALL_RPATH OFF)

install(TARGETS ccbf_manip_native LIBRARY DESTINATION .)
