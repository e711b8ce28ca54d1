// Benchmark peer: OpenVDB's meshToLevelSet (exterior and interior band of HALF_WIDTH voxels) on the same mesh and the
// same grid as voxelize --sdf HALF_WIDTH (grid placement from core): what a VDB user would otherwise run to make a
// signed distance field. Prints one JSON line: milliseconds of the conversion alone and the active voxel count.
//   vdb_sdf MESH -r N [HALF_WIDTH]
#include "peer_mesh.h"

#include <openvdb/tools/MeshToVolume.h>

#include <chrono>
#include <cstdio>
#include <string>

int main(int argc, char** argv)
{
    if ((argc != 4 && argc != 5) || std::string(argv[2]) != "-r")
    {
        std::fprintf(stderr, "usage: vdb_sdf MESH -r N [HALF_WIDTH]\n");
        return 1;
    }
    const PeerMesh m = loadPeerMesh(argv[1], std::stoi(argv[3]));
    const float halfWidth = argc == 5 ? std::stof(argv[4]) : 3.0f;
    const auto t0 = std::chrono::steady_clock::now();
    auto sdf = openvdb::tools::meshToLevelSet<openvdb::FloatGrid>(*m.xform, m.points, m.tris, m.quads, halfWidth);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::printf("{\"ms\": %.3f, \"active\": %llu}\n", ms, static_cast<unsigned long long>(sdf->activeVoxelCount()));
    return 0;
}
