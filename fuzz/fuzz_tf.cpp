/// The transfer-function text parser, then a lookup at a few positions.
#include "FuzzSupport.h"

#include <vdbc/scene/TransferFunction.h>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string text(reinterpret_cast<const char*>(data), size);
    vdbc_fuzz::expectOnlyVdbcErrors([&] {
        const vdbc::TransferFunction tf = vdbc::TransferFunction::parse(text, "fuzz");
        for (float u : {-1.0f, 0.0f, 0.25f, 0.5f, 1.0f, 2.0f}) (void)tf(u);
        (void)vdbc::TransferFunction::parse(tf.toText(), "round trip");
    });
    return 0;
}
