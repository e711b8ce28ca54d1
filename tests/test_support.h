#pragma once
// Helpers shared by the test suites: scratch folders and small generated meshes.
#include "base64.h"
#include "core/grid.h"
#include "core/mesh.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace vox::test
{

// A fresh, empty folder under the build tree, unique per test (named after the running test).
std::filesystem::path scratchDir();

// Writes `text` to `path` (binary, exact bytes) and returns the path.
std::filesystem::path writeFile(const std::filesystem::path& path, const std::string& text);

// The bytes of a file (empty if it cannot be read).
std::string readBytes(const std::filesystem::path& path);

// The names of the entries of a folder, sorted.
std::vector<std::string> listDir(const std::filesystem::path& dir);

// Writes `mesh` as an OBJ file (1-based "v"/"f" lines) and returns the path.
std::filesystem::path writeObj(const std::filesystem::path& path, const Mesh& mesh);

// An n^3 grid of unit voxels from the origin.
GridSpec unitGrid(int n);

// An axis-aligned box [lo, hi] as 12 triangles, outward-facing.
Mesh boxMesh(const Vec3f& lo, const Vec3f& hi);

// A UV sphere with `rings` latitude bands and 2*rings longitude segments.
Mesh sphereMesh(const Vec3f& centre, float radius, int rings);

// Every voxel of the grid: signedDistance's band value equals the brute-force distance to the nearest triangle
// (within 1e-5 voxel), its sign the inside rule computed on its own (insideVoxels, the fill's), and outside the band
// the signed background; the band's size goes to `bandVoxels` when given.
void expectDistanceBruteForce(const Mesh& m, const GridSpec& g, double hw, uint64_t* bandVoxels = nullptr);

// Random triangles around the grid [0, n)^3 (world = voxel units + origin), a quarter of them degenerate: slivers,
// segments, points, two equal vertices, and large ones across the grid.
Mesh randomSoup(uint32_t seed, int n, int count);

// A torus around the z axis.
Mesh torusMesh(const Vec3f& centre, float major, float minor, int segments);

// A binary glTF: the 12-byte header, the JSON chunk (padded with spaces) and, unless `bin` is empty, the BIN chunk
// (padded with zeros).
std::string glbContainer(std::string json, std::string bin, uint32_t version = 2);

// Runs f and returns the message of the E it throws; a test failure if it throws nothing or something else.
template <typename E, typename F> std::string expectThrows(F&& f)
{
    try
    {
        f();
    }
    catch (const E& e)
    {
        return e.what();
    }
    catch (const std::exception& e)
    {
        ADD_FAILURE() << "wrong exception type: " << e.what();
        return {};
    }
    ADD_FAILURE() << "no exception";
    return {};
}

// The exact CPU voxels (core/reference.h) of a mesh, sanitized first, on the grid of `resolution` voxels along the
// longest side of `box`: (count, canonical hash). Two meshes with the same voxels give the same pair.
std::pair<uint64_t, uint64_t> exactVoxels(Mesh mesh, const Aabb& box, int resolution);

// A glTF test buffer; every piece starts 4-byte aligned, as glTF requires of accessors.
class Bin
{
public:
    template <typename T> size_t add(std::initializer_list<T> values)
    {
        pad();
        const size_t offset = mBytes.size();
        for (T v : values)
            mBytes.append(reinterpret_cast<const char*>(&v), sizeof(T));
        return offset;
    }
    size_t addBytes(const std::string& bytes)
    {
        pad();
        const size_t offset = mBytes.size();
        mBytes += bytes;
        return offset;
    }
    size_t size() const { return mBytes.size(); }
    const std::string& bytes() const { return mBytes; }

private:
    void pad()
    {
        while (mBytes.size() % 4 != 0)
            mBytes += '\0';
    }
    std::string mBytes;
};

} // namespace vox::test
