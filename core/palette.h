#pragma once
// Colour palettes for indexed outputs (MagicaVoxel .vox): at most kMaxPaletteColors sRGB8 colours chosen
// deterministically from the colours of the voxels, whatever their order.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace vox
{

using Rgb8 = std::array<uint8_t, 3>;

constexpr size_t kMaxPaletteColors = 255; // MagicaVoxel: indices 1..255, 0 is empty

struct Palette
{
    std::vector<Rgb8> colors;     // at most the requested count, sorted by (r, g, b)
    std::vector<uint8_t> indices; // per input colour: its entry in `colors` (0-based)
};

// The palette of `colors` (one per voxel). When they hold at most maxColors distinct values, those values exactly.
// Otherwise Heckbert's median cut ("Color image quantization for frame buffer display", SIGGRAPH 1982) on the
// histogram of distinct colours: the box with the most voxels among those that can still be split is cut across its
// widest channel (ties: r, g, b) at the voxel-weighted median, until maxColors boxes; each box's entry is its
// voxel-weighted mean colour (rounded). Each voxel then takes the entry nearest its own colour (squared RGB
// distance, ties to the lower entry). The histogram is sorted before anything is chosen, so the result depends only
// on the multiset of colours, never on their order. maxColors in [1, kMaxPaletteColors].
Palette buildPalette(std::span<const Rgb8> colors, size_t maxColors = kMaxPaletteColors);

// At most maxColors colours, each one of `colors` (texels, for --palette-from-textures): the distinct colours when
// few, else the median cut above with each box's entry the member colour nearest its weighted mean (ties: the
// lower colour), so no entry is a blend. Sorted by (r, g, b); order-independent like buildPalette.
std::vector<Rgb8> memberPalette(std::span<const Rgb8> colors, size_t maxColors = kMaxPaletteColors);

// The entry of `palette` nearest `c` (squared RGB distance, ties to the lower entry); palette not empty.
uint8_t nearestEntry(std::span<const Rgb8> palette, const Rgb8& c);

} // namespace vox
