#pragma once
// A picture of a voxel set (voxelize preview, compare --diff-image): orthographic, one pixel buffer, no I/O here
// (io/png_io.cpp writes it). Deterministic: the same set, colours and options give the same pixels.
#include "core/palette.h"
#include "core/voxel_set.h"

#include <functional>
#include <vector>

namespace vox
{

enum class PreviewView
{
    X,   // from +x towards -x: right is -z, up is +y
    Y,   // from +y down: right is +x, up is -z
    Z,   // from +z towards -z: right is +x, up is +y
    Iso, // isometric from +x +y +z: the +x, +y and +z faces of each voxel, shaded 0.8, 1.0 and 0.65
};

struct Image
{
    int width = 0, height = 0;
    std::vector<uint8_t> rgb; // row 0 at the top
};

constexpr Rgb8 kPreviewBackground = {40, 40, 46};
constexpr Rgb8 kPreviewGrey = {215, 215, 215};

// `size` x `size` pixels (in [16, 8192]) showing the grid's whole box, centred. Axis views: each voxel a square of
// the nearest voxel's colour, shaded by depth (the nearest 1.0, the far side of the grid 0.4). `colorOf(i)` gives
// the colour of the i-th voxel in canonical order (kPreviewGrey where the file has no colour).
Image renderPreview(const VoxelSet& set, const std::function<Rgb8(uint64_t)>& colorOf, PreviewView view, int size);

} // namespace vox
