#pragma once
// Comparing and summarizing per-voxel attributes: what 'voxelize compare' and 'voxelize info' report about the
// colour, normal and material of two outputs or one (README "Attributes in the outputs").
#include "core/attributes.h"
#include "core/voxel_set.h"

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace vox
{

struct AttributeTolerance
{
    // Largest difference per channel, in steps of 8-bit sRGB, that still counts as equal: 1 absorbs the rounding of
    // the 8-bit formats against a float one and the GPU's fixed-point sums against the reference's.
    int colorSteps = 1;
    // Largest angle between two normals, in degrees, that still counts as equal: the int8 normals of a .raw are
    // within ~0.5 degrees of the floats they came from.
    double normalDegrees = 1.0;
};

// Attribute differences over the voxels both sets hold (on the same grid), for each attribute both have.
struct AttributeDiff
{
    uint32_t compared = 0;                                          // AttributeBits present in both
    uint64_t voxels = 0;                                            // voxels in both sets
    uint64_t colorDiffer = 0, normalDiffer = 0, materialDiffer = 0; // voxels beyond the tolerance
    int colorMaxSteps = 0;                                          // largest channel difference, 8-bit sRGB steps
    double normalMaxDegrees = 0;                                    // largest angle; 180 where one normal is zero
    uint64_t differ() const { return colorDiffer + normalDiffer + materialDiffer; }
};
// `aa` holds the attributes of `a` (in its canonical order), `ab` those of `b`. Throws RuntimeError when an
// attribute vector's size is not its set's count.
AttributeDiff diffAttributes(const VoxelSet& a, const VoxelAttributes& aa, const VoxelSet& b, const VoxelAttributes& ab,
                             const AttributeTolerance& tolerance);

// A digest of one file's attributes, independent of the format it came from where the format keeps 8-bit sRGB.
struct AttributeSummary
{
    std::array<double, 3> colorMean{}; // linear RGB, summed in canonical order
    uint64_t colorHash = 0;            // FNV-1a 64 over each voxel's 8-bit sRGB R, G, B in canonical order
    uint64_t zeroNormals = 0;          // voxels whose normal is zero (their triangle parts' normals cancel)
    uint64_t normalHash = 0;           // FNV-1a 64 over each voxel's normal as 3 x int8 (round(127 n)), as .raw stores it
    uint64_t materialHash = 0;         // FNV-1a 64 over each voxel's material, 4 bytes little-endian
    std::vector<std::pair<int32_t, uint64_t>> materials; // (material, voxels), most voxels first, ties by index
};
AttributeSummary summarize(const VoxelAttributes& attrs);

// The angle between two normals in degrees: 0 for two zero normals, 180 for a zero and a non-zero one.
double angleDegrees(const std::array<float, 3>& a, const std::array<float, 3>& b);

} // namespace vox
