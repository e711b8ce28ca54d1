#include "core/palette.h"

#include <algorithm>
#include <map>
#include <numeric>

namespace vox
{

namespace
{

struct Entry
{
    Rgb8 color;
    uint64_t count;
};

// A box of the median cut: entries [begin, end) of the histogram, sorted along the channel it was last cut on.
struct Box
{
    size_t begin, end;
    uint64_t voxels;
};

int widestChannel(const std::vector<Entry>& h, const Box& b, int& width)
{
    int best = 0;
    width = -1;
    for (int c = 0; c < 3; ++c)
    {
        uint8_t lo = 255, hi = 0;
        for (size_t i = b.begin; i < b.end; ++i)
        {
            lo = std::min(lo, h[i].color[size_t(c)]);
            hi = std::max(hi, h[i].color[size_t(c)]);
        }
        if (hi - lo > width)
        {
            width = hi - lo;
            best = c;
        }
    }
    return best;
}

// Splits `b` at the weighted median of its widest channel; false when it holds a single colour.
bool splitBox(std::vector<Entry>& h, const Box& b, Box& left, Box& right)
{
    if (b.end - b.begin < 2)
        return false;
    int width = 0;
    const int c = widestChannel(h, b, width);
    // Sorted by the channel, then by the whole colour: a total order, so equal inputs give equal cuts.
    std::sort(h.begin() + std::ptrdiff_t(b.begin), h.begin() + std::ptrdiff_t(b.end),
              [c](const Entry& x, const Entry& y)
              {
                  return x.color[size_t(c)] != y.color[size_t(c)] ? x.color[size_t(c)] < y.color[size_t(c)]
                                                                  : x.color < y.color;
              });
    uint64_t acc = 0;
    size_t cut = b.begin + 1;
    for (size_t i = b.begin; i + 1 < b.end; ++i)
    {
        acc += h[i].count;
        cut = i + 1;
        if (2 * acc >= b.voxels)
            break;
    }
    left = {b.begin, cut, 0};
    right = {cut, b.end, 0};
    for (size_t i = left.begin; i < left.end; ++i)
        left.voxels += h[i].count;
    right.voxels = b.voxels - left.voxels;
    return true;
}

int distance2(const Rgb8& a, const Rgb8& b)
{
    int d = 0;
    for (size_t k = 0; k < 3; ++k)
        d += (int(a[k]) - int(b[k])) * (int(a[k]) - int(b[k]));
    return d;
}

Rgb8 meanColor(const std::vector<Entry>& h, const Box& b, bool member)
{
    uint64_t sum[3] = {0, 0, 0};
    for (size_t i = b.begin; i < b.end; ++i)
        for (size_t c = 0; c < 3; ++c)
            sum[c] += uint64_t(h[i].color[c]) * h[i].count;
    Rgb8 m{};
    for (size_t c = 0; c < 3; ++c)
        m[c] = uint8_t((sum[c] + b.voxels / 2) / b.voxels);
    if (!member)
        return m;
    Rgb8 best = h[b.begin].color;
    for (size_t i = b.begin; i < b.end; ++i)
        if (distance2(h[i].color, m) < distance2(best, m) ||
            (distance2(h[i].color, m) == distance2(best, m) && h[i].color < best))
            best = h[i].color;
    return best;
}

std::vector<Rgb8> medianCut(std::vector<Entry> h, size_t maxColors, bool member)
{
    uint64_t total = 0;
    for (const Entry& e : h)
        total += e.count;
    std::vector<Box> boxes{{0, h.size(), total}};
    std::vector<bool> splittable{true};
    while (boxes.size() < maxColors)
    {
        // The box with the most voxels that holds more than one colour (ties: the first).
        size_t pick = boxes.size();
        for (size_t i = 0; i < boxes.size(); ++i)
            if (splittable[i] && boxes[i].end - boxes[i].begin > 1 &&
                (pick == boxes.size() || boxes[i].voxels > boxes[pick].voxels))
                pick = i;
        if (pick == boxes.size())
            break;
        Box left{}, right{};
        if (!splitBox(h, boxes[pick], left, right))
        {
            splittable[pick] = false;
            continue;
        }
        boxes[pick] = left;
        boxes.push_back(right);
        splittable.push_back(true);
    }
    std::vector<Rgb8> palette;
    for (const Box& b : boxes)
        palette.push_back(meanColor(h, b, member));
    std::sort(palette.begin(), palette.end());
    palette.erase(std::unique(palette.begin(), palette.end()), palette.end());
    return palette;
}

} // namespace

Palette buildPalette(std::span<const Rgb8> colors, size_t maxColors)
{
    maxColors = std::clamp<size_t>(maxColors, 1, kMaxPaletteColors);
    std::map<Rgb8, uint64_t> histogram;
    for (const Rgb8& c : colors)
        ++histogram[c];
    Palette p;
    if (histogram.size() <= maxColors)
        for (const auto& [c, n] : histogram)
            p.colors.push_back(c);
    else
    {
        std::vector<Entry> h;
        for (const auto& [c, n] : histogram)
            h.push_back({c, n});
        p.colors = medianCut(std::move(h), maxColors, false);
    }
    // One lookup per distinct colour, not per voxel.
    std::map<Rgb8, uint8_t> lookup;
    for (const auto& [c, n] : histogram)
        lookup[c] = nearestEntry(p.colors, c);
    p.indices.reserve(colors.size());
    for (const Rgb8& c : colors)
        p.indices.push_back(lookup[c]);
    return p;
}

uint8_t nearestEntry(std::span<const Rgb8> palette, const Rgb8& c)
{
    size_t best = 0;
    for (size_t i = 1; i < palette.size(); ++i)
        if (distance2(palette[i], c) < distance2(palette[best], c))
            best = i;
    return uint8_t(best);
}

std::vector<Rgb8> memberPalette(std::span<const Rgb8> colors, size_t maxColors)
{
    maxColors = std::clamp<size_t>(maxColors, 1, kMaxPaletteColors);
    std::map<Rgb8, uint64_t> histogram;
    for (const Rgb8& c : colors)
        ++histogram[c];
    std::vector<Entry> h;
    for (const auto& [c, n] : histogram)
        h.push_back({c, n});
    if (h.size() <= maxColors)
    {
        std::vector<Rgb8> all;
        for (const Entry& e : h)
            all.push_back(e.color);
        return all;
    }
    return medianCut(std::move(h), maxColors, true);
}

} // namespace vox
