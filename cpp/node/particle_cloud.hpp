// Copyright aerloc authors.
//
// The opt-in particle cloud of the live view (--particles-channel, issue 17): a downsampled,
// equally weighted picture of the filter's weighted particles in one aerloc.particles_t.
#pragma once

#include <cstdint>

#include "aerloc/particles.hpp"
#include "aerloc/particles_t.hpp"

namespace aerloc_node {

/// At most `max_particles` particles drawn from `particles` by systematic (low-variance)
/// resampling (Thrun et al., Probabilistic Robotics, Table 4.4): one offset r ∈ [0, 1/M) and M
/// evenly spaced pointers r + m/M over the cumulative normalised weights, so that each particle
/// appears about M·w times and the density of the drawn ones shows the distribution. The offset
/// comes from a generator seeded with (seed, utime): the same cloud at the same utime gives the
/// same draw. Particles with a non-finite position, yaw or weight are left out (weights are
/// normalised over the rest; when those weights do not sum to a positive number they count
/// equally), so every value published is finite; yaw is wrapped to (−π, π]. M is the smaller of
/// max_particles and the particles left with a positive weight; `total` is the filter's N after
/// the step (its resampling may have changed N since the pose's estimate).
aerloc::particles_t particle_cloud(const aerloc::Particles& particles, int64_t utime, int max_particles,
                                   uint64_t seed);

}  // namespace aerloc_node
