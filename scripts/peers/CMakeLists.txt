# Benchmark peers (scripts/bench.sh builds them on demand; not part of the default build or CI).
add_executable(vdb_udf EXCLUDE_FROM_ALL vdb_udf.cpp)
target_link_libraries(vdb_udf PRIVATE voxio voxcore OpenVDB::openvdb)
