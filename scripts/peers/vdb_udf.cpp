// Benchmark peer: OpenVDB's meshToUnsignedDistanceField (narrow band of 1 voxel) on the same mesh and the
// same grid as voxelize (grid placement from core), which is what a VDB user would otherwise run to bake a
// surface. Prints one JSON line: milliseconds of the conversion alone and the active voxel count.
//   vdb_udf MESH -r N
#include "peer_mesh.h"

#include <openvdb/tools/MeshToVolume.h>

#include <chrono>
#include <cstdio>
#include <string>

int main(int argc, char** argv)
{
    if (argc != 4 || std::string(argv[2]) != "-r")
    {
        std::fprintf(stderr, "usage: vdb_udf MESH -r N\n");
        return 1;
    }
    const PeerMesh m = loadPeerMesh(argv[1], std::stoi(argv[3]));
    const auto t0 = std::chrono::steady_clock::now();
    auto udf =
        openvdb::tools::meshToUnsignedDistanceField<openvdb::FloatGrid>(*m.xform, m.points, m.tris, m.quads, 1.0f);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::printf("{\"ms\": %.3f, \"active\": %llu}\n", ms, static_cast<unsigned long long>(udf->activeVoxelCount()));
    return 0;
}
