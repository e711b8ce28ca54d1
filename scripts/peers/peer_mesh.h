#pragma once
// What both OpenVDB peers (vdb_udf, vdb_sdf) start from: the mesh loaded and sanitized as voxelize does, the grid
// voxelize would place for -r N, and the mesh in OpenVDB's arrays with the transform of voxelize's outputs (voxel
// centres at o + (i + 1/2) s).
#include "core/grid.h"
#include "core/mesh.h"
#include "io/mesh_loader.h"

#include <openvdb/openvdb.h>

#include <string>
#include <vector>

struct PeerMesh
{
    vox::GridSpec grid;
    openvdb::math::Transform::Ptr xform;
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> tris;
    std::vector<openvdb::Vec4I> quads;
};

inline PeerMesh loadPeerMesh(const std::string& path, int resolution)
{
    openvdb::initialize();
    vox::Mesh mesh = vox::io::loadMesh(path);
    vox::sanitize(mesh);
    vox::GridRequest req;
    req.resolution = resolution;
    PeerMesh m;
    m.grid = vox::placeGrid(vox::bounds(mesh), req);
    m.xform = openvdb::math::Transform::createLinearTransform(m.grid.voxelSize);
    m.xform->postTranslate(openvdb::Vec3d(m.grid.origin[0], m.grid.origin[1], m.grid.origin[2]) +
                           0.5 * m.grid.voxelSize);
    m.points.reserve(mesh.positions.size());
    for (const auto& p : mesh.positions)
        m.points.emplace_back(p[0], p[1], p[2]);
    m.tris.reserve(mesh.triangles.size());
    for (const auto& t : mesh.triangles)
        m.tris.emplace_back(t[0], t[1], t[2]);
    return m;
}
