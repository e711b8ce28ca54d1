#include "core/grid.h"

#include "core/error.h"

#include <cmath>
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
    for (int i = 0; i < 3; ++i)
    {
        if (!std::isfinite(box.min[i]) || !std::isfinite(box.max[i]))
            throw UsageError("bounds are not finite");
        if (fixedBounds && !(box.min[i] < box.max[i]))
            throw UsageError("--bounds must have min < max on every axis (axis " + std::to_string(i) + ": " +
                             num(box.min[i]) + " .. " + num(box.max[i]) + ")");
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
    }
    return grid;
}

} // namespace vox
