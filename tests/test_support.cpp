#include "test_support.h"

#include "core/distance.h"
#include "core/grid.h"
#include "core/solid.h"
#include "core/reference.h"
#include "core/triangle_setup.h"
#include "core/voxel_set.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

namespace vox::test
{

std::string readBytes(const std::filesystem::path& path)
{
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

std::vector<std::string> listDir(const std::filesystem::path& dir)
{
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

std::filesystem::path scratchDir()
{
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "anon";
    for (char& c : name)
        if (c == '/')
            c = '_';
    auto dir = std::filesystem::path(VOXELIZE_TEST_TMP) / name;
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir;
}

std::filesystem::path writeFile(const std::filesystem::path& path, const std::string& text)
{
    std::ofstream out(path, std::ios::binary);
    out << text;
    return path;
}

Mesh boxMesh(const Vec3f& lo, const Vec3f& hi)
{
    Mesh m;
    for (int i = 0; i < 8; ++i)
        m.positions.push_back({(i & 1) ? hi[0] : lo[0], (i & 2) ? hi[1] : lo[1], (i & 4) ? hi[2] : lo[2]});
    // Two triangles per face, counter-clockwise seen from outside.
    const uint32_t faces[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
    for (const auto& f : faces)
    {
        m.triangles.push_back({f[0], f[1], f[2]});
        m.triangles.push_back({f[0], f[2], f[3]});
    }
    return m;
}

Mesh randomSoup(uint32_t seed, int n, int count)
{
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> pos(-2.0f, float(n) + 2.0f), small(-3.0f, 3.0f), tiny(-1e-4f, 1e-4f);
    Mesh m;
    for (int t = 0; t < count; ++t)
    {
        const Vec3f a{pos(rng), pos(rng), pos(rng)};
        Vec3f b{a[0] + small(rng), a[1] + small(rng), a[2] + small(rng)};
        Vec3f c{a[0] + small(rng), a[1] + small(rng), a[2] + small(rng)};
        switch (t % 8)
        {
        case 0: // sliver: c just off the segment ab
            for (int i = 0; i < 3; ++i)
                c[i] = 0.5f * (a[i] + b[i]) + tiny(rng);
            break;
        case 1: // segment: c on ab exactly (its midpoint in float)
            for (int i = 0; i < 3; ++i)
                c[i] = 0.5f * (a[i] + b[i]);
            break;
        case 2: // point
            b = a;
            c = a;
            break;
        case 3: // two vertices equal
            c = b;
            break;
        case 4: // large, across the grid
            b = {pos(rng), pos(rng), pos(rng)};
            c = {pos(rng), pos(rng), pos(rng)};
            break;
        default:
            break;
        }
        const uint32_t base = uint32_t(m.positions.size());
        m.positions.push_back(a);
        m.positions.push_back(b);
        m.positions.push_back(c);
        m.triangles.push_back({base, base + 1, base + 2});
    }
    return m;
}

GridSpec unitGrid(int n)
{
    GridSpec g;
    g.origin = {0, 0, 0};
    g.voxelSize = 1;
    g.dims = {n, n, n};
    return g;
}

Mesh sphereMesh(const Vec3f& centre, float radius, int rings)
{
    Mesh m;
    const int seg = 2 * rings;
    for (int i = 0; i <= rings; ++i)
    {
        const double th = M_PI * i / rings;
        for (int j = 0; j < seg; ++j)
        {
            const double ph = 2 * M_PI * j / seg;
            m.positions.push_back({centre[0] + float(radius * std::sin(th) * std::cos(ph)),
                                   centre[1] + float(radius * std::sin(th) * std::sin(ph)),
                                   centre[2] + float(radius * std::cos(th))});
        }
    }
    for (int i = 0; i < rings; ++i)
        for (int j = 0; j < seg; ++j)
        {
            const uint32_t a = i * seg + j, b = i * seg + (j + 1) % seg, c = a + seg, d = b + seg;
            m.triangles.push_back({a, c, b}); // degenerate at the poles: sanitize() drops those
            m.triangles.push_back({b, c, d});
        }
    return m;
}

Mesh torusMesh(const Vec3f& centre, float major, float minor, int segments)
{
    Mesh m;
    const int n = segments, k = segments / 2;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < k; ++j)
        {
            const double u = 2 * M_PI * i / n, v = 2 * M_PI * j / k;
            const double r = major + minor * std::cos(v);
            m.positions.push_back({centre[0] + float(r * std::cos(u)), centre[1] + float(r * std::sin(u)),
                                   centre[2] + float(minor * std::sin(v))});
        }
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < k; ++j)
        {
            const uint32_t a = i * k + j, b = ((i + 1) % n) * k + j, c = i * k + (j + 1) % k,
                           d = ((i + 1) % n) * k + (j + 1) % k;
            m.triangles.push_back({a, b, d});
            m.triangles.push_back({a, d, c});
        }
    return m;
}

std::filesystem::path writeObj(const std::filesystem::path& path, const Mesh& mesh)
{
    std::ostringstream obj;
    for (const auto& p : mesh.positions)
        obj << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
    for (const auto& t : mesh.triangles)
        obj << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
    return writeFile(path, obj.str());
}

void appendU32(std::string& out, uint32_t v)
{
    out.append(reinterpret_cast<const char*>(&v), 4);
}

std::string glbContainer(std::string json, std::string bin, uint32_t version)
{
    while (json.size() % 4 != 0)
        json += ' ';
    while (bin.size() % 4 != 0)
        bin += '\0';
    std::string out = "glTF";
    appendU32(out, version);
    appendU32(out, uint32_t(12 + 8 + json.size() + (bin.empty() ? 0 : 8 + bin.size())));
    appendU32(out, uint32_t(json.size()));
    out += "JSON";
    out += json;
    if (!bin.empty())
    {
        appendU32(out, uint32_t(bin.size()));
        out += std::string("BIN\0", 4);
        out += bin;
    }
    return out;
}

std::pair<uint64_t, uint64_t> exactVoxels(Mesh mesh, const Aabb& box, int resolution)
{
    sanitize(mesh);
    GridRequest request;
    request.resolution = resolution;
    request.bounds = box;
    const GridSpec grid = placeGrid(box, request);
    const SetupResult setup = setupTriangles(mesh, grid, Surface::Conservative);
    const VoxelSet set = voxelizeReference(setup.tris, grid);
    return {set.count(), voxelHash(set)};
}

// Every voxel of the grid: the band's value equals the brute-force distance (within 1e-5 voxel), its sign the
// inside rule computed on its own (insideVoxels, the fill's), and outside the band the signed background.
void expectDistanceBruteForce(const Mesh& m, const GridSpec& g, double hw, uint64_t* bandVoxels)
{
    const DistanceField f = signedDistance(m, g, hw);
    const VoxelSet inside = insideVoxels(m, g);
    std::vector<std::array<Vec3d, 3>> tris;
    for (const auto& t : m.triangles)
    {
        std::array<Vec3d, 3> v;
        for (int i = 0; i < 3; ++i)
            for (int a = 0; a < 3; ++a)
                v[i][a] = g.toVoxel(double(m.positions[t[i]][a]), a);
        tris.push_back(v);
    }
    uint64_t band = 0;
    for (int x = 0; x < g.dims[0]; ++x)
        for (int y = 0; y < g.dims[1]; ++y)
            for (int z = 0; z < g.dims[2]; ++z)
            {
                double best = HUGE_VAL;
                for (const auto& v : tris)
                    best = std::min(best, pointTriangleDistance2({x + 0.5, y + 0.5, z + 0.5}, v[0], v[1], v[2]));
                const double d = std::sqrt(best);
                const bool in = inside.contains(x, y, z);
                const float value = f.at(x, y, z);
                if (std::abs(d - hw) < 1e-9)
                    continue; // on the band's edge: either is right
                if (d < hw)
                {
                    ++band;
                    ASSERT_NEAR(std::abs(value), d * g.voxelSize, 1e-5 * g.voxelSize) << x << " " << y << " " << z;
                    if (value != 0)
                    {
                        ASSERT_EQ(value < 0, in) << x << " " << y << " " << z;
                    }
                }
                else
                    ASSERT_EQ(value, in ? -f.background : f.background) << x << " " << y << " " << z;
            }
    EXPECT_EQ(band, f.activeCount());
    if (bandVoxels)
        *bandVoxels = band;
}


} // namespace vox::test
