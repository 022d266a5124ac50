#pragma once
/// Umbrella header: the whole public C++ API of supsafe.

#include "supsafe/vehicle.hpp"
#include "supsafe/grid.hpp"
#include "supsafe/centerline.hpp"
#include "supsafe/kernel_params.hpp"
#include "supsafe/successor_table.hpp"
#include "supsafe/kernel.hpp"
#include "supsafe/kernel_audit.hpp"
#include "supsafe/pure_pursuit.hpp"
#include "supsafe/supervisor.hpp"
#include "supsafe/latency.hpp"
#include "supsafe/map_io.hpp"
