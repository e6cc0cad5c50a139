/// @file Bits.h
/// @brief A float's (or a double's) bit pattern and back, for the tests that compare values bit for bit (NaN
/// payloads and the sign of zero included).
#pragma once

#include <cstdint>
#include <cstring>

namespace vdbc {
namespace test {

inline uint32_t bits(float v)
{
    uint32_t b;
    std::memcpy(&b, &v, sizeof b);
    return b;
}

inline uint64_t bits64(double v)
{
    uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    return b;
}

inline float fromBits(uint32_t b)
{
    float v;
    std::memcpy(&v, &b, sizeof v);
    return v;
}

} // namespace test
} // namespace vdbc
