#include "core/grid.h"

#include "core/error.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace vox
{

namespace
{
std::string num(double v)
{
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}
} // namespace

GridSpec placeGrid(const Aabb& meshBounds, const GridRequest& request)
{
    if (request.resolution && request.voxelSize)
        throw UsageError("--resolution and --voxel-size are mutually exclusive");
    if (request.pad < 0 || request.pad > 4096)
        throw UsageError("--pad " + std::to_string(request.pad) + " is out of range (0..4096)");

    const bool fixedBounds = request.bounds.has_value();
    const Aabb box = fixedBounds ? *request.bounds : meshBounds;
    const char* boundsName = fixedBounds ? "--bounds" : "the mesh bounds";
    for (int i = 0; i < 3; ++i)
    {
        if (!std::isfinite(box.min[i]) || !std::isfinite(box.max[i]))
            throw UsageError(std::string(boundsName) + " are not finite");
        if (fixedBounds && !(box.min[i] < box.max[i]))
            throw UsageError("--bounds must have min < max on every axis (axis " + std::to_string(i) + ": " +
                             num(box.min[i]) + " .. " + num(box.max[i]) + ")");
        // -1e308 .. 1e308 is finite, but its extent overflows to infinity (and a NaN voxel count after it).
        if (!std::isfinite(box.max[i] - box.min[i]))
            throw UsageError(std::string(boundsName) + " span " + num(box.min[i]) + " .. " + num(box.max[i]) +
                             " on axis " + "xyz"[i] + ", an extent larger than a double holds");
    }
    double longest = 0;
    for (int i = 0; i < 3; ++i)
        longest = std::max(longest, box.max[i] - box.min[i]);

    double size = 0;
    if (request.voxelSize)
    {
        size = *request.voxelSize;
        if (!std::isfinite(size) || size <= 0)
            throw UsageError("--voxel-size must be a positive finite number, got " + num(size));
    }
    else
    {
        const int n = request.resolution.value_or(kDefaultResolution);
        if (n < 1 || n > kMaxGridDim)
            throw UsageError("--resolution " + std::to_string(n) + " is out of range (1.." +
                             std::to_string(kMaxGridDim) + ")");
        if (!(longest > 0))
            throw InputError("the mesh bounds have zero extent; use --voxel-size");
        size = longest / n;
        if (!fixedBounds)
            size *= 1.0 + 1.0 / kMaxGridDim; // N * s > extent for every N <= kMaxGridDim: exactly N voxels
    }

    if (!(std::isfinite(size) && size > 0))
        throw UsageError("the voxel size " + num(size) + " (the bounds' longest extent " + num(longest) + " over " +
                         std::to_string(request.resolution.value_or(256)) +
                         " voxels) is not a positive finite number; use --voxel-size");

    GridSpec grid;
    grid.voxelSize = size;
    for (int i = 0; i < 3; ++i)
    {
        const double extent = (box.max[i] - box.min[i]) / size;
        // Fixed bounds: the half-open box [min, max). Mesh bounds: cells containing every point of [min, max].
        const double cells = fixedBounds ? std::max(1.0, std::ceil(extent)) : std::floor(extent) + 1.0;
        const double total = cells + 2.0 * request.pad;
        if (!(total <= kMaxGridDim))
            throw UsageError("the grid would be " + num(total) + " voxels along axis " + "xyz"[i] + " (limit " +
                             std::to_string(kMaxGridDim) + "); use a coarser --resolution or --voxel-size");
        grid.dims[i] = int32_t(total);
        grid.origin[i] = box.min[i] - request.pad * size;
        const double far = grid.origin[i] + grid.dims[i] * size;
        if (!std::isfinite(grid.origin[i]) || !std::isfinite(far))
            throw UsageError(
                std::string("the grid would reach ") + num(std::isfinite(grid.origin[i]) ? far : grid.origin[i]) +
                " on axis " + "xyz"[i] + " (" + std::to_string(grid.dims[i]) + " voxels of " + num(size) +
                (request.pad ? ", --pad " + std::to_string(request.pad) : std::string()) +
                "), which is not a finite number; use a smaller --voxel-size" + (request.pad ? " or --pad" : ""));
    }
    checkGrid(grid);
    return grid;
}

void checkGrid(const GridSpec& grid)
{
    if (!(std::isfinite(grid.voxelSize) && grid.voxelSize > 0))
        throw UsageError("the voxel size " + num(grid.voxelSize) + " is not a positive finite number");
    for (int i = 0; i < 3; ++i)
    {
        if (grid.dims[i] < 1 || grid.dims[i] > kMaxGridDim)
            throw UsageError(std::string("the grid has ") + std::to_string(grid.dims[i]) + " voxels along axis " +
                             "xyz"[i] + " (1.." + std::to_string(kMaxGridDim) + ")");
        const double far = grid.origin[i] + grid.dims[i] * grid.voxelSize;
        if (!std::isfinite(grid.origin[i]) || !std::isfinite(far))
            throw UsageError(std::string("the grid's extent along axis ") + "xyz"[i] + " (" + num(grid.origin[i]) +
                             " .. " + num(far) + ") is not finite");
        const double reach = std::max(std::fabs(grid.origin[i]), std::fabs(far)) / grid.voxelSize;
        if (reach > kMaxCoordinateInVoxels)
            throw UsageError(std::string("the voxel size ") + num(grid.voxelSize) + " is too small for a grid at " +
                             num(std::max(std::fabs(grid.origin[i]), std::fabs(far))) + " on axis " + "xyz"[i] +
                             ": it lies " + num(reach) + " voxels from the world origin, where a double cannot " +
                             "place voxel boundaries (at most 2^40); use a larger --voxel-size, a smaller " +
                             "--resolution, or move the mesh nearer the origin");
    }
}

} // namespace vox
