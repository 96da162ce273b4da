// The compiled engine of a body with several feet (body.cpp), registered in the core's module.
#pragma once

#include <nanobind/nanobind.h>

namespace hopper::body {

void register_body(nanobind::module_& m);

}  // namespace hopper::body
