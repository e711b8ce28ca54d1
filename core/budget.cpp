#include "core/budget.h"

#include "core/error.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace vox
{

namespace
{

// Voxels of the triangle's bounding box clipped to the grid, 0 when it misses the grid (possible with --bounds).
double boxVoxels(const std::array<Vec3d, 3>& v, const GridSpec& grid)
{
    double voxels = 1;
    for (int a = 0; a < 3; ++a)
    {
        const double lo = std::max(std::floor(std::min({v[0][a], v[1][a], v[2][a]})), 0.0);
        const double hi = std::min(std::floor(std::max({v[0][a], v[1][a], v[2][a]})), double(grid.dims[a]) - 1);
        if (!(hi >= lo))
            return 0;
        voxels *= hi - lo + 1;
    }
    return voxels;
}

} // namespace

uint64_t estimateSurfaceVoxels(const Mesh& mesh, const GridSpec& grid)
{
    const double gridVoxels = double(grid.voxelCount());
    double sum = 0;
    for (const auto& t : mesh.triangles)
    {
        std::array<Vec3d, 3> v; // voxel units
        bool finite = true;
        for (int k = 0; k < 3; ++k)
            for (int a = 0; a < 3; ++a)
            {
                v[size_t(k)][size_t(a)] = grid.toVoxel(double(mesh.positions[t[size_t(k)]][size_t(a)]), a);
                finite = finite && std::isfinite(v[size_t(k)][size_t(a)]);
            }
        if (!finite)
            continue;
        const double box = boxVoxels(v, grid);
        if (box == 0)
            continue;
        const Vec3d e1{v[1][0] - v[0][0], v[1][1] - v[0][1], v[1][2] - v[0][2]};
        const Vec3d e2{v[2][0] - v[0][0], v[2][1] - v[0][1], v[2][2] - v[0][2]};
        const Vec3d e3{v[2][0] - v[1][0], v[2][1] - v[1][1], v[2][2] - v[1][2]};
        const Vec3d cross{e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        // |cross| * L1(unit normal) = L1(cross): twice the area times the voxels crossed per unit area.
        const double planeTerm = 0.5 * (std::fabs(cross[0]) + std::fabs(cross[1]) + std::fabs(cross[2]));
        auto length = [](const Vec3d& e) { return std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]); };
        const double perimeter = length(e1) + length(e2) + length(e3);
        sum += std::min(box, planeTerm + std::sqrt(3.0) * perimeter + 8.0);
        if (sum >= gridVoxels)
            return grid.voxelCount();
    }
    return uint64_t(std::ceil(sum));
}

void checkOutputBudget(const Mesh& mesh, const GridSpec& grid, uint64_t maxVoxels)
{
    const uint64_t estimate = estimateSurfaceVoxels(mesh, grid);
    if (estimate <= maxVoxels)
        return;
    throw UnsupportedError("the surface would occupy about " + std::to_string(estimate) + " voxels of the " +
                           std::to_string(grid.dims[0]) + "x" + std::to_string(grid.dims[1]) + "x" +
                           std::to_string(grid.dims[2]) + " grid (estimated from the triangles' areas), over the " +
                           "limit of " + std::to_string(maxVoxels) +
                           "; use a coarser --resolution or --voxel-size, or raise --max-voxels");
}

} // namespace vox
