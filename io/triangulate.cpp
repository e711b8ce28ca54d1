// Polygon triangulation for the OBJ loader's faces (see triangulatePolygon in loaders_internal.h).
//
// Ear clipping (Eberly, "Triangulation by Ear Clipping", 2002) in the plane of the polygon's Newell normal. Plain ear
// clipping is quadratic: every candidate ear is tested against every corner, and each clip erases from an array.
// One OBJ face of 65,536 corners (131 KB of text) took 9 s, 262,144 corners 146 s. Here:
// - a polygon whose corners all turn the same way and that winds once is convex: it is the fan (0, i, i + 1),
//   in linear time, as before;
// - otherwise the corners form a linked ring (a clip is O(1)); straight corners (collinear, repeated points,
//   zero-width spikes) bound no area and are dropped as soon as they appear; a candidate ear is tested only
//   against the corners that can lie in an ear of a simple polygon, the reflex ones, found through a sparse grid
//   whose cells are twice the ring's mean edge, rebuilt each time half the ring is gone (mapbox/earcut hashes by
//   z-order for the same purpose);
// - after a clip the search goes on one corner further, as earcut does: the ears stay small (fewer slivers, and a
//   small box for the grid query) instead of fanning from one corner across the whole polygon.
// Inputs built to defeat any box culling (thousands of long thin spikes, a long spiral strip) stop at a work limit
// proportional to the corner count.
#include "io/loaders_internal.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace vox::io::detail
{

namespace
{

class EarClipper
{
public:
    EarClipper(const Vec3f* points, uint32_t count, int axis, double turn, uint64_t& workLeft)
        : mCount(count), mTurn(turn), mU(count), mV(count), mNext(count), mPrev(count), mAlive(count, true),
          mBlocker(count, false), mIndexed(count, false), mNextInCell(count, kNone), mWorkLeft(workLeft)
    {
        const int u = (axis + 1) % 3;
        const int v = (axis + 2) % 3;
        for (uint32_t i = 0; i < count; ++i)
        {
            mU[i] = points[i][u];
            mV[i] = points[i][v];
            mNext[i] = i + 1 == count ? 0 : i + 1;
            mPrev[i] = i == 0 ? count - 1 : i - 1;
        }
    }

    Triangulation run(std::vector<std::array<uint32_t, 3>>& out);

private:
    static constexpr uint32_t kNone = UINT32_MAX;

    // Twice the signed area of (a, b, c), positive when it turns the polygon's way.
    double orient(uint32_t a, uint32_t b, uint32_t c) const
    {
        const double abx = mU[b] - mU[a];
        const double aby = mV[b] - mV[a];
        const double acx = mU[c] - mU[a];
        const double acy = mV[c] - mV[a];
        return mTurn * (abx * acy - aby * acx);
    }
    bool samePoint(uint32_t a, uint32_t b) const { return mU[a] == mU[b] && mV[a] == mV[b]; }
    bool reflexOrStraight(uint32_t i) const { return orient(mPrev[i], i, mNext[i]) <= 0; }

    // Convex and winding once: every corner turns the polygon's way and the turns add up to one full turn.
    bool convex() const;
    // Lists the blockers of the ring that starts at `start` in a grid sized to its mean edge (rebuilt whenever half
    // the corners have been clipped, so the ears, which grow as the ring thins out, stay a few cells wide).
    void buildIndex(uint32_t start, uint32_t remaining);
    // Marks i as a blocker (or not) for its current neighbours; a new blocker joins its cell's list.
    void refresh(uint32_t i);
    // Removes corner i from the ring (its triangle, if any, is the caller's).
    void unlink(uint32_t i);
    // Unlinks i if it is straight, then its neighbours if that made them straight, and so on.
    void dropStraight(uint32_t i);
    bool isEar(uint32_t c);
    // Whether blocker q keeps (p, c, n) from being an ear: inside or on it, and no corner of it.
    bool blocks(uint32_t q, uint32_t p, uint32_t c, uint32_t n) const
    {
        if (!mBlocker[q] || q == p || q == c || q == n || samePoint(q, p) || samePoint(q, c) || samePoint(q, n))
            return false;
        return orient(p, c, q) >= 0 && orient(c, n, q) >= 0 && orient(n, p, q) >= 0;
    }
    int64_t cellOf(double value, double min) const
    {
        return int64_t(std::min(double(1 << 30), std::max(0.0, std::floor((value - min) * mScale))));
    }
    static uint64_t key(int64_t cu, int64_t cv) { return uint64_t(cu) << 32 | uint64_t(cv); }
    bool spend(uint64_t work)
    {
        if (work > mWorkLeft)
        {
            mWorkLeft = 0;
            return false;
        }
        mWorkLeft -= work;
        return true;
    }

    uint32_t mCount;
    double mTurn;
    std::vector<double> mU, mV; // projected corners
    std::vector<uint32_t> mNext, mPrev;
    std::vector<bool> mAlive;   // still in the ring
    std::vector<bool> mBlocker; // alive and reflex in the current ring
    std::vector<bool> mIndexed; // listed in the current grid
    // Blockers by cell of a sparse grid: a singly linked list per occupied cell (mHeads, mNextInCell), so a corner
    // that turns reflex later (rounding does that on finely sampled curves) joins in O(1); and all of them in
    // mListed, scanned instead when an ear's box covers more cells than that. Clipped or now-convex corners stay
    // listed until the next rebuild and are skipped through mBlocker.
    double mMinU = 0, mMinV = 0, mScale = 0;
    std::unordered_map<uint64_t, uint32_t> mHeads;
    std::vector<uint32_t> mNextInCell;
    std::vector<uint32_t> mListed;
    uint32_t mBuiltAt = 0; // corners in the ring when the grid was built
    uint32_t mRemaining = 0;
    uint32_t mSurvivor = 0;         // a corner still in the ring, next to the last one removed
    std::vector<uint32_t> mPending; // dropStraight's work list
    uint64_t& mWorkLeft;            // corner visits, grid cells scanned and corner tests still allowed
};

bool EarClipper::convex() const
{
    double turning = 0;
    for (uint32_t i = 0; i < mCount; ++i)
    {
        if (reflexOrStraight(i))
            return false;
        const uint32_t p = mPrev[i], n = mNext[i];
        const double ax = mU[i] - mU[p], ay = mV[i] - mV[p];
        const double bx = mU[n] - mU[i], by = mV[n] - mV[i];
        turning += std::atan2(mTurn * (ax * by - ay * bx), ax * bx + ay * by);
    }
    // 2 pi for a convex polygon, 4 pi or more for a star that winds twice (a pentagram): no rounding can confuse them.
    return turning < 3 * std::acos(-1.0);
}

void EarClipper::buildIndex(uint32_t start, uint32_t remaining)
{
    double maxU = mU[start], maxV = mV[start], perimeter = 0;
    mMinU = mU[start];
    mMinV = mV[start];
    uint32_t i = start;
    do
    {
        mMinU = std::min(mMinU, mU[i]);
        mMinV = std::min(mMinV, mV[i]);
        maxU = std::max(maxU, mU[i]);
        maxV = std::max(maxV, mV[i]);
        const uint32_t n = mNext[i];
        perimeter += std::hypot(mU[n] - mU[i], mV[n] - mV[i]);
        i = n;
    } while (i != start);
    // Cells twice the mean edge: an ear of neighbouring corners spans a few; no finer than 2^-30 of the extent.
    const double extent = std::max(maxU - mMinU, maxV - mMinV);
    const double cell = std::max(2.0 * perimeter / remaining, std::ldexp(extent, -30));
    mScale = cell > 0 ? 1.0 / cell : 0.0;
    for (uint32_t q : mListed)
        mIndexed[q] = false;
    mListed.clear();
    mHeads.clear();
    mHeads.reserve(remaining);
    i = start;
    do
    {
        refresh(i);
        i = mNext[i];
    } while (i != start);
    mBuiltAt = remaining;
}

void EarClipper::refresh(uint32_t i)
{
    // Strictly reflex only: a straight corner is dropped as soon as it appears (dropStraight), and listing it would
    // leave a dead entry that every later query of its cell walks past.
    mBlocker[i] = orient(mPrev[i], i, mNext[i]) < 0;
    if (mBlocker[i] && !mIndexed[i])
    {
        mIndexed[i] = true;
        mListed.push_back(i);
        const auto [head, added] = mHeads.try_emplace(key(cellOf(mU[i], mMinU), cellOf(mV[i], mMinV)), kNone);
        mNextInCell[i] = head->second;
        head->second = i;
    }
}

bool EarClipper::isEar(uint32_t c)
{
    const uint32_t p = mPrev[c];
    const uint32_t n = mNext[c];
    if (orient(p, c, n) <= 0)
        return false; // reflex or straight corner
    const int64_t u0 = cellOf(std::min({mU[p], mU[c], mU[n]}), mMinU);
    const int64_t u1 = cellOf(std::max({mU[p], mU[c], mU[n]}), mMinU);
    const int64_t v0 = cellOf(std::min({mV[p], mV[c], mV[n]}), mMinV);
    const int64_t v1 = cellOf(std::max({mV[p], mV[c], mV[n]}), mMinV);
    if (double(u1 - u0 + 1) * double(v1 - v0 + 1) > double(mListed.size()))
    {
        // A large ear (the closing edge of a finely sampled arc): every listed blocker is cheaper than the cells.
        if (!spend(1 + mListed.size()))
            return false;
        for (uint32_t q : mListed)
            if (blocks(q, p, c, n))
                return false;
        return true;
    }
    for (int64_t cu = u0; cu <= u1; ++cu)
        for (int64_t cv = v0; cv <= v1; ++cv)
        {
            if (!spend(1))
                return false;
            const auto head = mHeads.find(key(cu, cv));
            for (uint32_t q = head == mHeads.end() ? kNone : head->second; q != kNone; q = mNextInCell[q])
            {
                if (!spend(1))
                    return false;
                if (blocks(q, p, c, n))
                    return false;
            }
        }
    return true;
}

void EarClipper::unlink(uint32_t i)
{
    const uint32_t p = mPrev[i];
    const uint32_t n = mNext[i];
    mNext[p] = n;
    mPrev[n] = p;
    mBlocker[i] = false;
    mAlive[i] = false;
    --mRemaining;
    mSurvivor = n;
    refresh(p);
    refresh(n);
}

void EarClipper::dropStraight(uint32_t i)
{
    mPending.push_back(i);
    while (!mPending.empty() && mRemaining > 3)
    {
        const uint32_t j = mPending.back();
        mPending.pop_back();
        if (!mAlive[j] || orient(mPrev[j], j, mNext[j]) != 0)
            continue;
        mPending.push_back(mPrev[j]);
        mPending.push_back(mNext[j]);
        unlink(j);
    }
    mPending.clear();
}

Triangulation EarClipper::run(std::vector<std::array<uint32_t, 3>>& out)
{
    if (convex())
    {
        for (uint32_t k = 1; k + 1 < mCount; ++k)
            out.push_back({0, k, k + 1});
        return Triangulation::Simple;
    }
    // The ring's remaining corners as a fan from the lowest-numbered one, in ring order: the last triangle, and the
    // rest of a polygon in which no ear is left.
    auto fan = [&](uint32_t any)
    {
        uint32_t first = any;
        for (uint32_t i = mNext[any]; i != any; i = mNext[i])
            first = std::min(first, i);
        for (uint32_t a = mNext[first]; mNext[a] != first; a = mNext[a])
            out.push_back({first, a, mNext[a]});
    };
    // Straight corners (collinear with their neighbours, repeated points, zero-width spikes) bound no area: they go
    // without a triangle, before and whenever a clip makes one. Left in, they would never be ears and would each be
    // tested against every ear nearby (one face of the same three corners repeated 21,845 times, all of them).
    mRemaining = mCount;
    mSurvivor = 1;
    for (uint32_t i = 0; i < mCount; ++i)
        dropStraight(i);
    uint32_t at = mSurvivor;
    buildIndex(at, mRemaining);
    uint32_t misses = 0;
    while (mRemaining > 3)
    {
        if (!spend(1))
            break;
        if (mRemaining <= mBuiltAt / 2)
        {
            if (!spend(mRemaining))
                break;
            buildIndex(at, mRemaining);
        }
        if (isEar(at))
        {
            const uint32_t p = mPrev[at];
            const uint32_t n = mNext[at];
            out.push_back({p, at, n});
            unlink(at);
            dropStraight(p);
            dropStraight(n);
            // Skip a corner: the next ear does not share the last one's apex (fewer slivers, smaller boxes).
            at = mNext[mAlive[n] ? n : mSurvivor];
            misses = 0;
        }
        else if (mWorkLeft == 0)
            break;
        else
        {
            at = mNext[at];
            if (++misses >= mRemaining)
            {
                fan(at); // no ear left: self-intersecting or folded
                return Triangulation::Tangled;
            }
        }
    }
    if (mRemaining > 3)
        return Triangulation::TooComplex;
    fan(at);
    return Triangulation::Simple;
}

} // namespace

Triangulation triangulatePolygon(const Vec3f* points, uint32_t count, std::vector<std::array<uint32_t, 3>>& out,
                                 uint64_t* workLeft)
{
    auto fan = [&]
    {
        for (uint32_t k = 1; k + 1 < count; ++k)
            out.push_back({0, k, k + 1});
    };
    if (count <= 3)
    {
        fan();
        return Triangulation::Simple;
    }

    // Newell's normal: the polygon's area vector, well defined for non-planar and concave polygons alike.
    double normal[3] = {0, 0, 0};
    for (uint32_t i = 0; i < count; ++i)
    {
        const Vec3f& a = points[i];
        const Vec3f& b = points[(i + 1) % count];
        normal[0] += (double(a[1]) - b[1]) * (double(a[2]) + b[2]);
        normal[1] += (double(a[2]) - b[2]) * (double(a[0]) + b[0]);
        normal[2] += (double(a[0]) - b[0]) * (double(a[1]) + b[1]);
    }
    int axis = 0;
    for (int k = 1; k < 3; ++k)
        if (std::fabs(normal[k]) > std::fabs(normal[axis]))
            axis = k;
    if (!std::isfinite(normal[0]) || !std::isfinite(normal[1]) || !std::isfinite(normal[2]) || normal[axis] == 0.0)
    {
        // No area (collinear corners) or non-finite coordinates: every split is as good, and core::sanitize drops
        // and counts the resulting triangles.
        fan();
        return Triangulation::Simple;
    }
    // Project along the dominant axis; with (u, v) = (axis + 1, axis + 2) the Newell component along `axis` is twice
    // the signed 2D area, so its sign says which way the polygon turns.
    const size_t before = out.size();
    uint64_t ownWork = kTriangulationWorkBase + kTriangulationWorkPerCorner * uint64_t(count);
    const Triangulation result =
        EarClipper(points, count, axis, normal[axis] > 0 ? 1.0 : -1.0, workLeft ? *workLeft : ownWork).run(out);
    if (result == Triangulation::TooComplex)
        out.resize(before);
    return result;
}

} // namespace vox::io::detail
