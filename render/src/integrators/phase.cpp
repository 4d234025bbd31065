// phase.cpp — the phase functions of the physical model and the asymmetry → g relation
// (marcher.h).
#include "cloudbake/render/marcher.h"

#include <algorithm>
#include <cmath>

namespace cloudbake::render {

double anisotropyFromU(double u)
{
    // Taxén eq. 3.14-3.15 (the Cornette-Shanks relation between g and the asymmetry u).
    const double x = 5.0 / 9.0 * u + 125.0 / 729.0 * u * u * u +
                     std::sqrt(64.0 / 27.0 - 325.0 / 243.0 * u * u + 1250.0 / 2187.0 * u * u * u * u);
    return 5.0 / 9.0 * u - (4.0 / 3.0 - 25.0 / 81.0 * u * u) * std::cbrt(1.0 / x) + std::cbrt(x);
}

double phase(format::PhaseFunction f, double g, double mu)
{
    constexpr double kPi = 3.14159265358979323846;
    mu = std::min(1.0, std::max(-1.0, mu));
    const double x = std::max(1e-12, 1.0 + g * g - 2.0 * g * mu);
    const double denom = x * std::sqrt(x);
    if (f == format::PhaseFunction::CornetteShanks)
        return 3.0 * (1.0 - g * g) / (8.0 * kPi * (2.0 + g * g)) * (1.0 + mu * mu) / denom;
    return (1.0 - g * g) / (4.0 * kPi * denom);
}

} // namespace cloudbake::render
