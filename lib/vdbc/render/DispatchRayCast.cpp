// Instantiations for the ray-casting samplings (regular steps, cell faces).
#include "vdbc/render/IntegratorImpl.h"

namespace vdbc {
namespace detail {

template std::unique_ptr<SideIntegrator> makeForSampling(const IntegratorArgs&, const RegularSampling&);
template std::unique_ptr<SideIntegrator> makeForSampling(const IntegratorArgs&, const CellFaceSampling&);

} // namespace detail
} // namespace vdbc
