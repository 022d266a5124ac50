#pragma once
/// Umbrella header: the whole public C++ API of supsafe (every header of this folder; the test
/// umbrella_header_complete checks that none is missing). supsafe/detail/ is not API.

#include "supsafe/vehicle.hpp"
#include "supsafe/grid.hpp"
#include "supsafe/map_io.hpp"
#include "supsafe/centerline.hpp"
#include "supsafe/collision.hpp"
#include "supsafe/lidar.hpp"
#include "supsafe/simulator.hpp"
#include "supsafe/kernel_params.hpp"
#include "supsafe/kernel.hpp"
#include "supsafe/kernel_audit.hpp"
#include "supsafe/pure_pursuit.hpp"
#include "supsafe/supervisor.hpp"
