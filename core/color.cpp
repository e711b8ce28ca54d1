// sRGB transfer functions (IEC 61966-2-1), declared in core/attributes.h.
#include "core/attributes.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace vox
{

namespace
{

double decode(double c)
{
    return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

// kThresholds[k]: the linear value halfway, in encoded terms, between codes k and k + 1, so that encoding is a search
// instead of a pow: every 8-bit output then rounds to nearest by the same comparisons on every platform, and a code
// decoded by srgbToLinear (strictly between its two thresholds) encodes back to itself.
const std::array<float, 255>& thresholds()
{
    static const std::array<float, 255> t = []
    {
        std::array<float, 255> out{};
        for (int k = 0; k < 255; ++k)
            out[size_t(k)] = float(decode((k + 0.5) / 255.0));
        return out;
    }();
    return t;
}

} // namespace

float srgbToLinear(float encoded)
{
    return float(decode(double(std::clamp(encoded, 0.0f, 1.0f))));
}

uint8_t linearToSrgb8(float linear)
{
    if (!(linear > 0.0f)) // also NaN
        return 0;
    const auto& t = thresholds();
    // The number of thresholds below `linear`; a value exactly on one rounds up, as round-half-up does.
    return uint8_t(std::upper_bound(t.begin(), t.end(), linear) - t.begin());
}

} // namespace vox
