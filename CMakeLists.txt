cmake_minimum_required(VERSION 3.25)
project(plateau VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PLATEAU_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(PLATEAU_BUILD_TESTS "Build the test suite" ON)
option(PLATEAU_BUILD_BENCH "Build the benchmarks" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(CGAL REQUIRED)
find_package(embree 3 REQUIRED)

# -Wno-restrict: GCC 12 reports false overlaps in std::string concatenation at -O3 (GCC bug 105329).
set(PLATEAU_WARNINGS -Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor -Werror -Wno-restrict)
if(PLATEAU_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- library ---------------------------------------------------------------
file(GLOB_RECURSE PLATEAU_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
add_library(plateau STATIC ${PLATEAU_SOURCES})
target_include_directories(plateau PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(plateau PRIVATE ${PLATEAU_WARNINGS})
target_link_libraries(plateau PUBLIC Eigen3::Eigen TBB::tbb nlohmann_json::nlohmann_json
                              PRIVATE CGAL::CGAL embree)
target_compile_definitions(plateau PUBLIC PLATEAU_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                   PRIVATE CGAL_DISABLE_ROUNDING_MATH_CHECK)

# ---- built-in scenes (begin) -----------------------------------------------
# Every scenes/*.json is embedded into a generated source at configure time, so built-in scene
# names work from any directory; the JSON files stay the single source of truth.
file(GLOB PLATEAU_SCENE_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scenes/*.json)
list(SORT PLATEAU_SCENE_FILES)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PLATEAU_SCENE_FILES})
set(PLATEAU_SCENE_DATA "")
set(PLATEAU_SCENE_ENTRIES "")
set(PLATEAU_SCENE_COUNT 0)
foreach(scene_file IN LISTS PLATEAU_SCENE_FILES)
  get_filename_component(scene_name ${scene_file} NAME_WE)
  file(READ ${scene_file} scene_hex HEX)
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "'\\\\x\\1'," scene_bytes "${scene_hex}")
  string(APPEND PLATEAU_SCENE_DATA
         "constexpr char kScene${PLATEAU_SCENE_COUNT}[] = {${scene_bytes}'\\0'};\n")
  string(APPEND PLATEAU_SCENE_ENTRIES
         "    {\"${scene_name}\", {kScene${PLATEAU_SCENE_COUNT}, sizeof(kScene${PLATEAU_SCENE_COUNT}) - 1}},\n")
  math(EXPR PLATEAU_SCENE_COUNT "${PLATEAU_SCENE_COUNT} + 1")
endforeach()
configure_file(${PROJECT_SOURCE_DIR}/src/scene/builtin_scenes.cpp.in
               ${PROJECT_BINARY_DIR}/generated/builtin_scenes.cpp @ONLY)
target_sources(plateau PRIVATE ${PROJECT_BINARY_DIR}/generated/builtin_scenes.cpp)
# ---- built-in scenes (end) -------------------------------------------------

# ---- command line ----------------------------------------------------------
file(GLOB PLATEAU_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/apps/plateau/*.cpp)
add_executable(plateau_cli ${PLATEAU_CLI_SOURCES})
set_target_properties(plateau_cli PROPERTIES OUTPUT_NAME plateau)
target_compile_options(plateau_cli PRIVATE ${PLATEAU_WARNINGS})
target_link_libraries(plateau_cli PRIVATE plateau CLI11::CLI11)

# ---- tests -----------------------------------------------------------------
if(PLATEAU_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PLATEAU_BUILD_BENCH AND EXISTS ${PROJECT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
