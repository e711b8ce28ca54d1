include(GoogleTest)

# One GoogleTest executable per library; a test file joins by its prefix (core_*_test.cpp, ...).
function(voxelize_test_suite name libs)
    file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}_*_test.cpp)
    if(NOT sources)
        return()
    endif()
    add_executable(${name}_tests ${sources} test_support.cpp)
    target_include_directories(${name}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(${name}_tests PRIVATE ${libs} GTest::gtest GTest::gtest_main)
    target_compile_definitions(${name}_tests PRIVATE VOXELIZE_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
                                                      VOXELIZE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(${name}_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${name})
endfunction()

voxelize_test_suite(core "voxcore")
# io_voxel_io_test.cpp opens outputs with plain OpenVDB to check them independently of our reader;
# io_attribute_test.cpp writes its PNG textures with stb_image_write and reads the loaders' warnings from spdlog;
# io_gltf_compression_test.cpp encodes its Draco and meshopt files with those libraries.
voxelize_test_suite(io "voxio;voxcore;OpenVDB::openvdb;vox_stb;spdlog::spdlog;vox_draco;vox_meshopt")
voxelize_test_suite(gpu "voxgpu;voxcore;spdlog::spdlog")
voxelize_test_suite(bake "voxbake;voxio;voxgpu;voxcore")
# cli_run_test.cpp decodes the preview PNGs with stb_image.
voxelize_test_suite(cli "voxcli;voxio;voxgpu;voxcore;vox_stb")

# Golden command-line cases: tests/golden/cases.txt, checked by tests/golden/run_golden.sh.
add_test(NAME golden
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/golden/run_golden.sh $<TARGET_FILE:voxelize>
                 ${CMAKE_CURRENT_SOURCE_DIR}/golden ${CMAKE_CURRENT_BINARY_DIR}/golden_work)
set_tests_properties(golden PROPERTIES LABELS golden)

# Client programs opening the outputs (issue 12): tests/clients/*. Skipped (exit 77) where the client is not installed.
add_test(NAME clients_nrrd_vtk
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/clients/nrrd_vtk.py $<TARGET_FILE:voxelize>
                 ${CMAKE_CURRENT_BINARY_DIR}/clients_nrrd_vtk)
set_tests_properties(clients_nrrd_vtk PROPERTIES LABELS clients SKIP_RETURN_CODE 77)
# A --fill solid .vdb (its interior as active tiles) through pyopenvdb, against voxelize info and the .nhdr of the bake.
add_test(NAME clients_solid_pyopenvdb
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/clients/solid_pyopenvdb.py $<TARGET_FILE:voxelize>
                 ${CMAKE_CURRENT_BINARY_DIR}/clients_solid_pyopenvdb)
set_tests_properties(clients_solid_pyopenvdb PROPERTIES LABELS clients SKIP_RETURN_CODE 77)

# The Dask driver (scripts/voxelize_dask.py) on a LocalCluster of 2 workers, one of them killed mid-shard. Debian's
# python3 with python3-distributed (scripts/install-deps.sh): /usr/bin first, ahead of any other python3 on PATH.
find_program(VOXELIZE_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(VOXELIZE_PYTHON3 python3 REQUIRED)
add_test(NAME dask_driver
         COMMAND ${VOXELIZE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/dask_driver_test.py $<TARGET_FILE:voxelize>
                 ${PROJECT_SOURCE_DIR}/scripts ${CMAKE_CURRENT_BINARY_DIR}/dask_work)
set_tests_properties(dask_driver PROPERTIES LABELS dask TIMEOUT 300)
