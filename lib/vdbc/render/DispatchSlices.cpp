// Instantiations for the slice samplings (3D texture, shear-warp).
#include "vdbc/render/IntegratorImpl.h"

namespace vdbc {
namespace detail {

template std::unique_ptr<SideIntegrator> makeForSampling(const IntegratorArgs&, const AxisSliceSampling&);
template std::unique_ptr<SideIntegrator> makeForSampling(const IntegratorArgs&, const ViewSliceSampling&);

} // namespace detail
} // namespace vdbc
