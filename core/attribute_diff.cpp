#include "core/attribute_diff.h"

#include "core/error.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <map>

namespace vox
{

namespace
{

void checkSizes(const VoxelSet& set, const VoxelAttributes& attrs, const char* which)
{
    const uint64_t n = set.count();
    const auto ok = [&](uint32_t bit, size_t size) { return size == ((attrs.mask & bit) ? n : 0); };
    if (!ok(kAttrColor, attrs.color.size()) || !ok(kAttrNormal, attrs.normal.size()) ||
        !ok(kAttrMaterial, attrs.material.size()))
        throw RuntimeError(std::string("the attributes of ") + which + " do not match its " + std::to_string(n) +
                           " voxels");
}

} // namespace

double angleDegrees(const std::array<float, 3>& a, const std::array<float, 3>& b)
{
    double dot = 0, la = 0, lb = 0;
    for (size_t i = 0; i < 3; ++i)
    {
        dot += double(a[i]) * b[i];
        la += double(a[i]) * a[i];
        lb += double(b[i]) * b[i];
    }
    if (la == 0 || lb == 0)
        return la == lb ? 0.0 : 180.0;
    const double c = std::clamp(dot / std::sqrt(la * lb), -1.0, 1.0);
    return std::acos(c) * (180.0 / 3.14159265358979323846);
}

AttributeDiff diffAttributes(const VoxelSet& a, const VoxelAttributes& aa, const VoxelSet& b, const VoxelAttributes& ab,
                             const AttributeTolerance& tolerance)
{
    checkSizes(a, aa, "the first file");
    checkSizes(b, ab, "the second file");
    AttributeDiff d;
    d.compared = aa.mask & ab.mask;
    const std::vector<uint64_t> sa = brickStarts(a.bricks()), sb = brickStarts(b.bricks());
    const auto& ba = a.bricks();
    const auto& bb = b.bricks();
    const auto compare = [&](uint64_t i, uint64_t j)
    {
        ++d.voxels;
        if (d.compared & kAttrColor)
        {
            int steps = 0;
            for (size_t c = 0; c < 3; ++c)
                steps =
                    std::max(steps, std::abs(int(linearToSrgb8(aa.color[i][c])) - int(linearToSrgb8(ab.color[j][c]))));
            d.colorMaxSteps = std::max(d.colorMaxSteps, steps);
            d.colorDiffer += steps > tolerance.colorSteps;
        }
        if (d.compared & kAttrNormal)
        {
            const double angle = angleDegrees(aa.normal[i], ab.normal[j]);
            d.normalMaxDegrees = std::max(d.normalMaxDegrees, angle);
            d.normalDiffer += angle > tolerance.normalDegrees;
        }
        if (d.compared & kAttrMaterial)
            d.materialDiffer += aa.material[i] != ab.material[j];
    };
    // Both brick lists are sorted: walk them together, comparing the voxels of the bricks both have.
    for (size_t i = 0, j = 0; i < ba.size() && j < bb.size();)
    {
        if (ba[i].coord < bb[j].coord)
        {
            ++i;
            continue;
        }
        if (bb[j].coord < ba[i].coord)
        {
            ++j;
            continue;
        }
        for (uint32_t w = 0; w < 8; ++w)
            for (uint64_t bits = ba[i].bits[w] & bb[j].bits[w]; bits; bits &= bits - 1)
            {
                const uint32_t bit = w * 64 + uint32_t(std::countr_zero(bits));
                compare(sa[i] + rankInBrick(ba[i].bits, bit), sb[j] + rankInBrick(bb[j].bits, bit));
            }
        ++i;
        ++j;
    }
    return d;
}

AttributeSummary summarize(const VoxelAttributes& attrs)
{
    AttributeSummary s;
    uint64_t h = 14695981039346656037ull;
    for (const auto& c : attrs.color)
        for (size_t i = 0; i < 3; ++i)
        {
            s.colorMean[i] += c[i];
            h = (h ^ linearToSrgb8(c[i])) * 1099511628211ull;
        }
    if (!attrs.color.empty())
        for (double& m : s.colorMean)
            m /= double(attrs.color.size());
    s.colorHash = attrs.color.empty() ? 0 : h;
    uint64_t hn = 14695981039346656037ull;
    for (const auto& n : attrs.normal)
    {
        s.zeroNormals += n[0] == 0 && n[1] == 0 && n[2] == 0;
        for (const float c : n)
            hn = (hn ^ uint8_t(int8_t(std::lround(std::clamp(c, -1.0f, 1.0f) * 127.0f)))) * 1099511628211ull;
    }
    s.normalHash = attrs.normal.empty() ? 0 : hn;
    uint64_t hm = 14695981039346656037ull;
    for (const int32_t m : attrs.material)
        for (int b = 0; b < 4; ++b)
            hm = (hm ^ ((uint32_t(m) >> (8 * b)) & 0xFF)) * 1099511628211ull;
    s.materialHash = attrs.material.empty() ? 0 : hm;
    std::map<int32_t, uint64_t> counts;
    for (const int32_t m : attrs.material)
        ++counts[m];
    s.materials.assign(counts.begin(), counts.end());
    std::stable_sort(s.materials.begin(), s.materials.end(),
                     [](const auto& x, const auto& y) { return x.second > y.second; });
    return s;
}

} // namespace vox
