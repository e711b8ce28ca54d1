# libFuzzer targets, built only with -DVOXELIZE_FUZZ=ON (top CMakeLists.txt), run by scripts/fuzz.sh.
# A target is fuzz_NAME.cpp (one LLVMFuzzerTestOneInput) plus one voxelize_fuzz_target(NAME) line below;
# scripts/fuzz.sh reads the names from these lines. Seeds, dictionaries (NAME.dict) and regressions: README.md.
add_library(voxfuzz_support OBJECT fuzz_support.cpp tinyobjloader_impl.cpp)
target_link_libraries(voxfuzz_support PUBLIC voxio voxcore spdlog::spdlog fmt::fmt)

function(voxelize_fuzz_target name)
    add_executable(fuzz_${name} fuzz_${name}.cpp)
    target_link_libraries(fuzz_${name} PRIVATE voxfuzz_support)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endfunction()

# Writes the seed corpora (make_seeds.cpp); a plain program, same sanitizers.
add_executable(fuzz_seeds make_seeds.cpp)
# stb_image_write for the PNGs of the attribute seeds.
target_link_libraries(fuzz_seeds PRIVATE voxfuzz_support vox_stb)

voxelize_fuzz_target(obj)
voxelize_fuzz_target(gltf)
voxelize_fuzz_target(glb)
voxelize_fuzz_target(vdb)
voxelize_fuzz_target(nhdr)
voxelize_fuzz_target(ply)
voxelize_fuzz_target(binvox)
voxelize_fuzz_target(vox)
voxelize_fuzz_target(nvdb)
voxelize_fuzz_target(stl)
voxelize_fuzz_target(ply_mesh)
voxelize_fuzz_target(off)
