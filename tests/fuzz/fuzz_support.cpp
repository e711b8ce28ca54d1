#include "fuzz_support.h"

#include "core/error.h"
#include "core/voxel_set.h"
#include "io/mesh_loader.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <bit>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <optional>
#include <typeinfo>

#include <unistd.h>

namespace fs = std::filesystem;

namespace vox::fuzz
{

bool validPartName(std::string_view name)
{
    if (name.empty() || name.size() > 64 || name.front() == '.')
        return false;
    return std::all_of(name.begin(), name.end(),
                       [](char c)
                       {
                           return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                                  c == '.' || c == '_' || c == '-';
                       });
}

namespace
{

// One folder per process, reused by every execution: creating and removing a folder per input would cost more
// than most inputs take to parse. libFuzzer leaves through _Exit after a finding, so the atexit handler does not
// always run; scripts/fuzz.sh points VOXELIZE_FUZZ_TMP at a folder it removes itself.
const std::string& privateDir()
{
    // Never destroyed: the atexit handler below runs after static destructors registered later.
    static const std::string& dir = *new std::string(
        []
        {
            std::string base;
            if (const char* env = std::getenv("VOXELIZE_FUZZ_TMP"); env && *env)
                base = env;
            else if (access("/dev/shm", W_OK) == 0)
                base = "/dev/shm"; // tmpfs: no disk traffic for millions of small files
            else if (const char* tmp = std::getenv("TMPDIR"); tmp && *tmp)
                base = tmp;
            else
                base = "/tmp";
            std::error_code ec;
            fs::create_directories(base, ec);
            std::string templ = base + "/voxelize-fuzz-XXXXXX";
            if (!mkdtemp(templ.data()))
            {
                std::fprintf(stderr, "fuzz: cannot create a folder under %s: %s\n", base.c_str(), std::strerror(errno));
                std::abort();
            }
            std::atexit(
                []
                {
                    std::error_code e;
                    fs::remove_all(privateDir(), e);
                });
            return templ;
        }());
    return dir;
}

std::string hex64(uint64_t v)
{
    char buf[32];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
    return buf;
}

// The digest `voxelize info` prints (cli/cli.cpp digestJson), as one string; file name and format aside.
std::string digest(const io::VoxelFile& file)
{
    const VoxelSet& set = file.set;
    const GridSpec& g = set.grid();
    std::string d = "dims " + std::to_string(g.dims[0]) + " " + std::to_string(g.dims[1]) + " " +
                    std::to_string(g.dims[2]) + "; origin " + hex64(std::bit_cast<uint64_t>(g.origin[0])) + " " +
                    hex64(std::bit_cast<uint64_t>(g.origin[1])) + " " + hex64(std::bit_cast<uint64_t>(g.origin[2])) +
                    "; voxel size " + hex64(std::bit_cast<uint64_t>(g.voxelSize)) + "; occupied " +
                    std::to_string(set.count());
    Vec3i lo, hi;
    if (set.bbox(lo, hi))
        d += "; bbox " + std::to_string(lo[0]) + " " + std::to_string(lo[1]) + " " + std::to_string(lo[2]) + " .. " +
             std::to_string(hi[0]) + " " + std::to_string(hi[1]) + " " + std::to_string(hi[2]);
    d += "; hash " + hex64(voxelHash(set));
    auto meta = file.meta.entries;
    std::sort(meta.begin(), meta.end());
    for (const auto& [k, v] : meta)
        d += "; meta '" + k + "'='" + v + "'";
    // The attributes bit for bit: a format's reader gives back exactly what its writer stored.
    const VoxelAttributes& a = file.attrs;
    if (!a.empty())
    {
        uint64_t h = 14695981039346656037ull;
        const auto add = [&](uint32_t word) { h = (h ^ word) * 1099511628211ull; };
        for (const auto& c : a.color)
            for (const float v : c)
                add(std::bit_cast<uint32_t>(v));
        for (const auto& n : a.normal)
            for (const float v : n)
                add(std::bit_cast<uint32_t>(v));
        for (const int32_t m : a.material)
            add(uint32_t(m));
        d += "; attributes " + std::to_string(a.mask) + " " + std::to_string(a.color.size()) + " " +
             std::to_string(a.normal.size()) + " " + std::to_string(a.material.size()) + " " + hex64(h);
    }
    return d;
}

const char* extensionOf(Format f)
{
    switch (f)
    {
    case Format::Vdb:
        return ".vdb";
    case Format::Raw:
        return ".nhdr";
    case Format::Ply:
        return ".ply";
    case Format::Binvox:
        return ".binvox";
    case Format::Vox:
        return ".vox";
    case Format::Nvdb:
        return ".nvdb";
    }
    return "";
}

} // namespace

std::vector<Part> splitParts(std::string_view input)
{
    std::vector<Part> parts;
    size_t pos = input.size();
    if (const void* hit = memmem(input.data(), input.size(), kFileMarker.data(), kFileMarker.size()))
        pos = size_t(static_cast<const char*>(hit) - input.data());
    parts.push_back({"", input.substr(0, pos)});
    while (pos < input.size())
    {
        const size_t nameBegin = pos + kFileMarker.size();
        size_t nameEnd = input.find('\n', nameBegin);
        if (nameEnd == std::string_view::npos)
            nameEnd = input.size();
        const size_t begin = std::min(nameEnd + 1, input.size());
        size_t next = input.size();
        if (const void* hit =
                memmem(input.data() + begin, input.size() - begin, kFileMarker.data(), kFileMarker.size()))
            next = size_t(static_cast<const char*>(hit) - input.data());
        parts.push_back({std::string(input.substr(nameBegin, nameEnd - nameBegin)), input.substr(begin, next - begin)});
        pos = next;
    }
    return parts;
}

std::string joinParts(std::string_view main, const std::vector<std::pair<std::string, std::string>>& companions)
{
    std::string out(main);
    for (const auto& [name, bytes] : companions)
        out += std::string(kFileMarker) + name + "\n" + bytes;
    return out;
}

InputFiles::InputFiles(const uint8_t* data, size_t size, const std::string& mainName)
{
    const std::string& dir = privateDir();
    std::error_code ec;
    for (const fs::directory_entry& e : fs::directory_iterator(dir, ec))
        fs::remove_all(e.path(), ec);

    const std::vector<Part> parts = splitParts(std::string_view(reinterpret_cast<const char*>(data), size));
    mMain = path(mainName);
    for (size_t i = 0; i < parts.size(); ++i)
    {
        const Part& part = parts[i];
        if (i > 0 && (!validPartName(part.name) || part.name == mainName))
            continue;
        const std::string file = i == 0 ? mMain : path(part.name);
        std::FILE* f = std::fopen(file.c_str(), "wb");
        if (!f || std::fwrite(part.bytes.data(), 1, part.bytes.size(), f) != part.bytes.size() || std::fclose(f) != 0)
        {
            std::fprintf(stderr, "fuzz: cannot write %s: %s\n", file.c_str(), std::strerror(errno));
            std::abort();
        }
    }
}

std::string InputFiles::path(const std::string& name) const
{
    return privateDir() + "/" + name;
}

void finding(const std::string& what)
{
    std::fprintf(stderr, "fuzz finding: %s\n", what.c_str());
    std::fflush(stderr);
    std::abort();
}

void expectVoxError(const std::function<void()>& body)
{
    try
    {
        body();
    }
    catch (const Error&)
    {
    }
    catch (const std::exception& e)
    {
        finding(std::string("uncaught ") + typeid(e).name() + " (not a vox::Error): " + e.what());
    }
    catch (...)
    {
        finding("uncaught exception of a type not derived from std::exception");
    }
}

void checkMesh(Mesh mesh)
{
    const size_t n = mesh.positions.size();
    for (size_t t = 0; t < mesh.triangles.size(); ++t)
        for (uint32_t i : mesh.triangles[t])
            if (i >= n)
                finding("triangle " + std::to_string(t) + " uses vertex " + std::to_string(i) + " of " +
                        std::to_string(n));
    sanitize(mesh);
    (void)bounds(mesh);
}

namespace
{

void checkAttributes(const Mesh& mesh, const char* when)
{
    const size_t n = mesh.triangles.size();
    auto inStep = [&](size_t size, size_t per, const char* what)
    {
        if (size != 0 && size != per * n)
            finding(std::string(when) + ": " + what + " has " + std::to_string(size) + " entries for " +
                    std::to_string(n) + " triangles");
    };
    inStep(mesh.triangleMaterial.size(), 1, "triangleMaterial");
    inStep(mesh.cornerUv.size(), 3, "cornerUv");
    inStep(mesh.cornerColor.size(), 3, "cornerColor");
    for (const int32_t m : mesh.triangleMaterial)
        if (m < -1 || m >= int64_t(mesh.materials.size()))
            finding(std::string(when) + ": triangle material " + std::to_string(m) + " of " +
                    std::to_string(mesh.materials.size()));
    for (const Material& m : mesh.materials)
        if (m.baseColorTexture.texture < -1 || m.baseColorTexture.texture >= int64_t(mesh.textures.size()))
            finding(std::string(when) + ": material texture " + std::to_string(m.baseColorTexture.texture) + " of " +
                    std::to_string(mesh.textures.size()));
    for (const Texture& t : mesh.textures)
        if (t.width == 0 || t.height == 0 || t.rgba.size() != size_t(t.width) * t.height * 4)
            finding(std::string(when) + ": texture " + t.source + " of " + std::to_string(t.width) + " x " +
                    std::to_string(t.height) + " has " + std::to_string(t.rgba.size()) + " bytes");
}

bool sameBytes(const auto& a, const auto& b)
{
    // memcmp of an empty vector's null data is undefined, even for 0 bytes.
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0);
}

} // namespace

void checkMeshLoads(const std::string& path)
{
    std::optional<Mesh> plain;
    expectVoxError([&] { plain = io::loadMesh(path); });
    io::LoadOptions options;
    options.attributes = true;
    options.maxInputBytes = kAttributeInputBytes;
    std::optional<Mesh> full;
    expectVoxError([&] { full = io::loadMesh(path, options); });
    if (plain)
    {
        if (!plain->materials.empty() || !plain->textures.empty() || !plain->triangleMaterial.empty() ||
            !plain->cornerUv.empty() || !plain->cornerColor.empty())
            finding("a load without attributes filled an attribute");
        checkMesh(*plain);
    }
    if (!full)
        return;
    // Bytes, not values: NaN coordinates are kept (sanitize counts them).
    if (plain && (!sameBytes(plain->positions, full->positions) || !sameBytes(plain->triangles, full->triangles)))
        finding("loading with attributes changed the geometry");
    checkAttributes(*full, "loaded");
    Mesh sanitized = *full;
    sanitize(sanitized);
    checkAttributes(sanitized, "sanitized");
    checkMesh(std::move(*full));
}

void checkVoxelFile(const io::VoxelFile& file)
{
    const VoxelSet& set = file.set;
    const GridSpec& g = set.grid();
    const auto& bricks = set.bricks();
    for (size_t i = 0; i < bricks.size(); ++i)
    {
        if (bricks[i].empty())
            finding("brick " + std::to_string(i) + " is empty: the set is not canonical");
        if (i > 0 && !(bricks[i - 1].coord < bricks[i].coord))
            finding("bricks " + std::to_string(i - 1) + " and " + std::to_string(i) + " are out of order");
    }
    Vec3i lo, hi;
    if (set.bbox(lo, hi))
        for (int a = 0; a < 3; ++a)
            if (lo[a] < 0 || hi[a] >= g.dims[a])
                finding("a voxel lies outside the grid on axis " + std::to_string(a) + ": " + std::to_string(lo[a]) +
                        ".." + std::to_string(hi[a]) + " of " + std::to_string(g.dims[a]));
    const std::string before = digest(file);

    // Round trip through the same format's writer, on sets small enough that it costs about what the read did.
    if (set.count() > (1u << 16) || (file.format == Format::Raw && g.voxelCount() > (1u << 18)))
        return;
    const std::string out = privateDir() + "/roundtrip" + extensionOf(file.format);
    try
    {
        io::checkWritable(out, file.format, g, uint64_t(1) << 18, file.attrs.mask);
        io::writeVoxels(out, file.format, set, file.attrs, file.meta, uint64_t(1) << 18);
    }
    catch (const Error&)
    {
        return; // a set the writer refuses (reserved or unsafe metadata key, voxel size OpenVDB cannot store)
    }
    std::string after;
    try
    {
        after = digest(io::readVoxels(out));
    }
    catch (const Error& e)
    {
        finding(std::string("written back, the file does not read again: ") + e.what());
    }
    // The one change a writer makes on purpose: binvox pads a non-cubic grid with empty voxels to a cube of its
    // longest side (io/binvox_io.cpp), its readers assuming one scale for a cube; the voxels and the origin stay.
    std::string expected = before;
    if (file.format == Format::Binvox)
    {
        const int n = std::max({g.dims[0], g.dims[1], g.dims[2]});
        expected = "dims " + std::to_string(n) + " " + std::to_string(n) + " " + std::to_string(n) +
                   before.substr(before.find(';'));
    }
    if (after != expected)
        finding("written back and read again, the digest changed:\n  read:  " + before + "\n  again: " + after);
}

} // namespace vox::fuzz

extern "C" int LLVMFuzzerInitialize(int*, char***)
{
    if (const char* log = std::getenv("VOXELIZE_FUZZ_LOG"); !log || std::strcmp(log, "1") != 0)
        spdlog::set_level(spdlog::level::off);
    return 0;
}
