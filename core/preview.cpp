#include "core/preview.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace vox
{

namespace
{

// A pixel buffer with a depth per pixel (larger = nearer); a splat replaces a pixel only when strictly nearer, so
// ties keep the first voxel in canonical order.
struct Canvas
{
    int size;
    std::vector<float> depth;
    std::vector<uint8_t> rgb;
    explicit Canvas(int s) : size(s), depth(size_t(s) * size_t(s), -std::numeric_limits<float>::infinity())
    {
        rgb.resize(size_t(s) * size_t(s) * 3);
        for (size_t i = 0; i < depth.size(); ++i)
            for (size_t c = 0; c < 3; ++c)
                rgb[i * 3 + c] = kPreviewBackground[c];
    }
    void put(int x, int y, float d, const Rgb8& c, float shade)
    {
        if (x < 0 || y < 0 || x >= size || y >= size)
            return;
        const size_t i = size_t(y) * size_t(size) + size_t(x);
        if (!(d > depth[i]))
            return;
        depth[i] = d;
        for (size_t k = 0; k < 3; ++k)
            rgb[i * 3 + k] = uint8_t(std::lround(std::clamp(float(c[k]) * shade, 0.0f, 255.0f)));
    }
};

// The axis view: screen axes (u right, v up) and the depth axis, as grid axes with a sign.
struct AxisMap
{
    int u, v, d;
    bool flipU, flipV;
};

AxisMap axisMap(PreviewView view)
{
    switch (view)
    {
    case PreviewView::X: return {2, 1, 0, true, false};
    case PreviewView::Y: return {0, 2, 1, false, true};
    default: return {0, 1, 2, false, false};
    }
}

void renderAxis(Canvas& canvas, const VoxelSet& set, const std::function<Rgb8(uint64_t)>& colorOf, PreviewView view)
{
    const AxisMap m = axisMap(view);
    const Vec3i& dims = set.grid().dims;
    const int du = std::max(dims[size_t(m.u)], 1), dv = std::max(dims[size_t(m.v)], 1),
              dd = std::max(dims[size_t(m.d)], 1);
    const double scale = double(canvas.size) / double(std::max(du, dv));
    const double offU = 0.5 * (canvas.size - scale * du), offV = 0.5 * (canvas.size - scale * dv);
    uint64_t i = 0;
    set.forEach(
        [&](int x, int y, int z)
        {
            const int p[3] = {x, y, z};
            const int u = m.flipU ? du - 1 - p[m.u] : p[m.u];
            const int v = m.flipV ? dv - 1 - p[m.v] : p[m.v];
            const float depth = float(p[m.d]); // the viewer is on the + side
            const float shade = 0.4f + 0.6f * (dd > 1 ? depth / float(dd - 1) : 1.0f);
            const Rgb8 c = colorOf(i++);
            // Pixels whose centres fall in the voxel's square; at least the one under its centre.
            const int x0 = int(std::ceil(offU + scale * u - 0.5)), x1 = int(std::ceil(offU + scale * (u + 1) - 0.5));
            const int row = dv - 1 - v; // image rows go down
            const int y0 = int(std::ceil(offV + scale * row - 0.5)), y1 = int(std::ceil(offV + scale * (row + 1) - 0.5));
            if (x1 <= x0 || y1 <= y0)
            {
                canvas.put(int(offU + scale * (u + 0.5)), int(offV + scale * (row + 0.5)), depth, c, shade);
                return;
            }
            for (int py = y0; py < y1; ++py)
                for (int px = x0; px < x1; ++px)
                    canvas.put(px, py, depth, c, shade);
        });
}

constexpr double kCos30 = 0.86602540378443865;

void renderIso(Canvas& canvas, const VoxelSet& set, const std::function<Rgb8(uint64_t)>& colorOf)
{
    const Vec3i& d = set.grid().dims;
    // Screen position of a grid point, in voxel units: right = (x - z) cos 30, down = (x + z) / 2 - y.
    const auto sx = [](double x, double z) { return (x - z) * kCos30; };
    const auto sy = [](double x, double y, double z) { return 0.5 * (x + z) - y; };
    double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
    for (int c = 0; c < 8; ++c)
    {
        const double x = (c & 1) ? d[0] : 0, y = (c & 2) ? d[1] : 0, z = (c & 4) ? d[2] : 0;
        lo[0] = std::min(lo[0], sx(x, z));
        hi[0] = std::max(hi[0], sx(x, z));
        lo[1] = std::min(lo[1], sy(x, y, z));
        hi[1] = std::max(hi[1], sy(x, y, z));
    }
    const double k = double(canvas.size) / std::max({hi[0] - lo[0], hi[1] - lo[1], 1.0}); // pixels a voxel unit
    const double offX = 0.5 * (canvas.size - k * (hi[0] - lo[0])) - k * lo[0];
    const double offY = 0.5 * (canvas.size - k * (hi[1] - lo[1])) - k * lo[1];
    const double w = kCos30 * k, r = k; // the hexagon's half width and circumradius, in pixels
    uint64_t i = 0;
    set.forEach(
        [&](int x, int y, int z)
        {
            const double cx = offX + k * sx(x + 0.5, z + 0.5), cy = offY + k * sy(x + 0.5, y + 0.5, z + 0.5);
            const float depth = float(x + y + z);
            const Rgb8 c = colorOf(i++);
            bool drawn = false;
            for (int py = int(std::ceil(cy - r - 0.5)); py <= int(std::floor(cy + r - 0.5)); ++py)
                for (int px = int(std::ceil(cx - w - 0.5)); px <= int(std::floor(cx + w - 0.5)); ++px)
                {
                    const double dx = px + 0.5 - cx, dy = py + 0.5 - cy, ax = std::abs(dx);
                    if (ax > w)
                        continue;
                    float shade;
                    if (std::abs(dy + 0.5 * r) <= 0.5 * r * (1.0 - ax / w)) // top rhombus (+y face)
                        shade = 1.0f;
                    else if (dy >= -ax / kCos30 * 0.5 && dy <= r - ax / kCos30 * 0.5)
                        shade = dx >= 0 ? 0.8f : 0.65f; // +x face on the right, +z on the left
                    else
                        continue;
                    canvas.put(px, py, depth, c, shade);
                    drawn = true;
                }
            if (!drawn)
                canvas.put(int(std::floor(cx)), int(std::floor(cy)), depth, c, 1.0f);
        });
}

} // namespace

Image renderPreview(const VoxelSet& set, const std::function<Rgb8(uint64_t)>& colorOf, PreviewView view, int size)
{
    size = std::clamp(size, 16, 8192);
    Canvas canvas(size);
    if (view == PreviewView::Iso)
        renderIso(canvas, set, colorOf);
    else
        renderAxis(canvas, set, colorOf, view);
    Image img;
    img.width = img.height = size;
    img.rgb = std::move(canvas.rgb);
    return img;
}

} // namespace vox
