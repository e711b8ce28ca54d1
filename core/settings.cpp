#include "core/settings.h"

#include <charconv>

namespace vox
{

std::string shortestText(double v)
{
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

const char* toString(Mode m)
{
    switch (m)
    {
    case Mode::None: return "none";
    case Mode::Msaa: return "msaa";
    case Mode::Edge: return "edge";
    case Mode::Hw: return "hw";
    case Mode::Auto: return "auto";
    }
    return "?";
}

const char* toString(Surface s)
{
    return s == Surface::Thin ? "thin" : "conservative";
}

const char* toString(Format f)
{
    switch (f)
    {
    case Format::Vdb: return "vdb";
    case Format::Raw: return "raw";
    case Format::Ply: return "ply";
    case Format::Binvox: return "binvox";
    case Format::Vox: return "vox";
    case Format::Nvdb: return "nvdb";
    }
    return "?";
}

const char* toString(Fill f)
{
    return f == Fill::Solid ? "solid" : "surface";
}

void Metadata::set(const std::string& key, const std::string& value)
{
    for (auto& [k, v] : entries)
        if (k == key)
        {
            v = value;
            return;
        }
    entries.emplace_back(key, value);
}

const std::string* Metadata::find(const std::string& key) const
{
    for (const auto& [k, v] : entries)
        if (k == key)
            return &v;
    return nullptr;
}

} // namespace vox
