// Benchmark peer: OpenVDB's meshToLevelSet (exterior and interior band of HALF_WIDTH voxels) on the same mesh and the
// same grid as voxelize --sdf HALF_WIDTH (grid placement from core): what a VDB user would otherwise run to make a
// signed distance field. Prints one JSON line: milliseconds of the conversion alone and the active voxel count.
//   vdb_sdf MESH -r N [HALF_WIDTH]
#include "core/grid.h"
#include "core/mesh.h"
#include "io/mesh_loader.h"

#include <openvdb/openvdb.h>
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
    openvdb::initialize();
    vox::Mesh mesh = vox::io::loadMesh(argv[1]);
    vox::sanitize(mesh);
    vox::GridRequest req;
    req.resolution = std::stoi(argv[3]);
    const float halfWidth = argc == 5 ? std::stof(argv[4]) : 3.0f;
    const vox::GridSpec grid = vox::placeGrid(vox::bounds(mesh), req);
    auto xform = openvdb::math::Transform::createLinearTransform(grid.voxelSize);
    xform->postTranslate(openvdb::Vec3d(grid.origin[0], grid.origin[1], grid.origin[2]) + 0.5 * grid.voxelSize);
    std::vector<openvdb::Vec3s> points;
    points.reserve(mesh.positions.size());
    for (const auto& p : mesh.positions)
        points.emplace_back(p[0], p[1], p[2]);
    std::vector<openvdb::Vec3I> tris;
    tris.reserve(mesh.triangles.size());
    for (const auto& t : mesh.triangles)
        tris.emplace_back(t[0], t[1], t[2]);
    const std::vector<openvdb::Vec4I> quads;
    const auto t0 = std::chrono::steady_clock::now();
    auto sdf = openvdb::tools::meshToLevelSet<openvdb::FloatGrid>(*xform, points, tris, quads, halfWidth);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::printf("{\"ms\": %.3f, \"active\": %llu}\n", ms, static_cast<unsigned long long>(sdf->activeVoxelCount()));
    return 0;
}
