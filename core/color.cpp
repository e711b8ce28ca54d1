#include "core/attributes.h"

#include <algorithm>
#include <cmath>

namespace vox
{

std::string attributeList(uint32_t mask, char separator)
{
    std::string list;
    for (const auto& [bit, name] : kAttributeNames)
        if (mask & bit)
        {
            if (!list.empty())
                list += separator;
            list += name;
        }
    return list.empty() ? "none" : list;
}

float srgbToLinear(float encoded)
{
    const float c = std::clamp(encoded, 0.0f, 1.0f);
    return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

uint8_t linearToSrgb8(float linear)
{
    if (!(linear > 0.0f)) // also NaN
        return 0;
    if (linear >= 1.0f)
        return 255;
    const float c = linear <= 0.0031308f ? linear * 12.92f : 1.055f * std::pow(linear, 1.0f / 2.4f) - 0.055f;
    return uint8_t(std::lround(c * 255.0f));
}

} // namespace vox
