// Cooperative cancellation (core/cancel.h): a request counts only inside a CancelScope, and the reference
// voxelizer polls for it between tiles.
#include "core/cancel.h"
#include "core/reference.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <csignal>

using namespace vox;

TEST(Cancel, RequestOutsideAScopeIsRefused)
{
    EXPECT_FALSE(requestCancel(SIGTERM)); // the signal handler then takes the immediate path
    EXPECT_EQ(cancelRequested(), 0);
    EXPECT_NO_THROW(throwIfCancelled());
}

TEST(Cancel, FirstRequestInAScopeWinsAndThrows)
{
    {
        CancelScope scope;
        EXPECT_TRUE(requestCancel(SIGTERM));
        EXPECT_FALSE(requestCancel(SIGINT)); // a second signal: the handler removes temporaries and dies
        EXPECT_EQ(cancelRequested(), SIGTERM);
        try
        {
            throwIfCancelled();
            ADD_FAILURE() << "no CancelledError";
        }
        catch (const CancelledError& e)
        {
            EXPECT_EQ(e.signal, SIGTERM);
            EXPECT_EQ(e.code(), ExitCode::Cancelled);
        }
    }
    clearCancel();
    EXPECT_EQ(cancelRequested(), 0);
}

TEST(Cancel, ReferenceVoxelizerStopsBetweenTiles)
{
    Mesh mesh = test::sphereMesh({0, 0, 0}, 1, 16);
    sanitize(mesh);
    GridRequest req;
    req.resolution = 64;
    const GridSpec grid = placeGrid(bounds(mesh), req);
    const auto tris = setupTriangles(mesh, grid, Surface::Conservative).tris;
    EXPECT_GT(voxelizeReference(tris, grid).count(), 0u);
    CancelScope scope;
    ASSERT_TRUE(requestCancel(SIGINT));
    EXPECT_THROW(voxelizeReference(tris, grid), CancelledError);
    clearCancel();
}
