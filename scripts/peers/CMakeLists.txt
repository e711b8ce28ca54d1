# Benchmark peers (scripts/bench.sh builds them on demand; not part of the default build or CI).
add_executable(vdb_udf EXCLUDE_FROM_ALL vdb_udf.cpp)
target_link_libraries(vdb_udf PRIVATE voxio voxcore OpenVDB::openvdb)
# The --sdf peer: meshToLevelSet with the same half width (scripts/bench.sh --sdf).
add_executable(vdb_sdf EXCLUDE_FROM_ALL vdb_sdf.cpp)
target_link_libraries(vdb_sdf PRIVATE voxio voxcore OpenVDB::openvdb)
# The OBJ load bench: the parser against the tinyobjloader path (scripts/bench.sh --load, issue 12).
add_executable(obj_load EXCLUDE_FROM_ALL obj_load.cpp)
target_link_libraries(obj_load PRIVATE voxio voxcore)
