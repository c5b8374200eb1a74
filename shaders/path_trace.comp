#version 460
// path: Monte Carlo volumetric path tracing (survey section 4.6), the ground
// truth of the lit techniques. The medium is the ray caster's: extinction
// sigma_t(x) = -ln(1 - alpha(f(x))) / delta_ref from the transfer function,
// single-scattering albedo its colour c(f(x)), on the same sampled field
// (page table, atlas, blending across levels). Light: directional and point
// lights, and an environment: the uniform radiance La ka (frame.ambient) or
// a lat-long map (illumination/path.cpp builds its sampling tables). The
// phase function is Henyey-Greenstein with parameter g (0: isotropic).
//
// Per sample of a pixel: the camera ray through the pixel centre; free
// paths by delta (null-collision) tracking against a majorant per cell of
// a grid finer than the bricks (illumination/path.cpp); at each real collision the throughput
// takes the albedo, next-event estimation adds each light through a
// ratio-tracked shadow ray, and a direction drawn from the phase continues
// the path. A directional light of colour Ll has irradiance 4 pi Ll, so that
// single scattering under the isotropic phase is c Ll T_l, pwi's source
// term; a point light the same at every distance (not attenuated, as phong
// and sh treat it; docs/rendering.md, "path"). A path that leaves the
// volume after a collision adds the environment. A uniform environment
// comes only that way (in a white furnace every path then brings back
// exactly La ka). A map is also sampled at each collision, a direction drawn
// in proportion to its texels' radiance times solid angle, and the two
// ways to reach it are weighted by the power heuristic (Veach's multiple
// importance sampling), so that a small bright sun and a broad sky both
// converge.
//
// Output per pixel: the mean over the samples of the radiance (zero on
// paths whose camera ray does not collide) and of whether the camera ray
// collided, which estimates alpha = 1 - T: the same premultiplied colour and
// alpha as the ray caster, composited over the background the same way.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(local_size_x = kWorkgroupSize, local_size_y = kWorkgroupSize, local_size_z = 1) in;

// Per majorant cell (cells of C = B / K level-0 voxels, K = path.count.w
// per brick edge, x fastest over the volume): an upper bound of sigma_t
// (world units^-1) over everything a sample there can read; 0 where the
// cell's brick is invisible or has no slot.
layout(std430, binding = 9) readonly buffer MajorantBlock { float majorant[]; };
layout(std140, binding = 10) uniform PathBlock {
    uvec4 count;        // x: samples per pixel, y: bounces (scattering events per path), z: seed, w: K
    vec4 phase;         // x: Henyey-Greenstein g
    uvec4 environment;  // x, y: the map's width and height; z: 1 where it has light to sample
} path;
// The map's tables (path.cpp, environmentTables): per texel radiance and
// the solid-angle density of sampling it, then each row's cumulative
// distribution, then the rows'.
layout(std430, binding = 11) readonly buffer EnvironmentBlock { float env[]; };
// Constant 1: the environment is a map (else the uniform La ka).
layout(constant_id = 1) const bool kEnvironmentMap = false;

const float kPi = 3.14159265358979;

// Random numbers: a PCG state per path, seeded from pixel, sample and seed.
float rand(inout uint state) {
    float r = float(pcgHash(state) >> 8u) * (1.0 / 16777216.0);  // [0, 1)
    state = state * 747796405u + 2891336453u;
    return r;
}

uint samplesTaken = 0u;

// The medium at index position p inside level-0 brick b (entry e, resident
// and visible): sigma_t (world^-1) and the albedo.
vec4 mediumAt(vec3 p, uint e, uvec3 b) {
    vec3 pc = clamp(p, vec3(0.0), vec3(frame.volumeDims.xyz) - 1.0);
    vec4 rgba = transfer(sampleVolume(e, pc, b));
    ++samplesTaken;
    return vec4(rgba.rgb, sigmaT(rgba.a, frame.march.w));
}

// A walk over the majorant cells a ray oI + t dI crosses (a 3D DDA on the
// cell grid, faces at multiples of C; the border cells reach to the box).
struct CellWalk {
    ivec3 c, stepDir;
    vec3 tNext, tDelta;
};

uint cellSize() { return frame.volumeDims.w / path.count.w; }
uvec3 cellGrid() { return (frame.volumeDims.xyz + cellSize() - 1u) / cellSize(); }
uint cellIndex(uvec3 c) { uvec3 g = cellGrid(); return c.x + g.x * (c.y + g.y * c.z); }
uint cellPage(ivec3 c) { return pageIndex(uvec3(c) / path.count.w); }

// A border cell reaches to the box's face, where the ray's range ends anyway.
void walkBorder(inout CellWalk w) {
    ivec3 g = ivec3(cellGrid());
    for (int a = 0; a < 3; ++a)
        if ((w.stepDir[a] < 0 && w.c[a] == 0) || (w.stepDir[a] > 0 && w.c[a] == g[a] - 1)) w.tNext[a] = 3.0e38;
}

CellWalk walkStart(vec3 oI, vec3 dI, float t) {
    CellWalk w;
    float C = float(cellSize());
    vec3 p = clamp(oI + t * dI, vec3(0.0), vec3(frame.volumeDims.xyz) - 1.0);
    w.c = ivec3(min(uvec3(p) / cellSize(), cellGrid() - 1u));
    for (int a = 0; a < 3; ++a) {
        if (abs(dI[a]) < 1e-20) {
            w.stepDir[a] = 0;
            w.tNext[a] = 3.0e38;
            w.tDelta[a] = 3.0e38;
        } else if (dI[a] > 0.0) {
            w.stepDir[a] = 1;
            w.tNext[a] = (float(w.c[a] + 1) * C - oI[a]) / dI[a];
            w.tDelta[a] = C / dI[a];
        } else {
            w.stepDir[a] = -1;
            w.tNext[a] = (float(w.c[a]) * C - oI[a]) / dI[a];
            w.tDelta[a] = -C / dI[a];
        }
    }
    walkBorder(w);
    return w;
}

float walkExit(CellWalk w) { return min(w.tNext.x, min(w.tNext.y, w.tNext.z)); }

// To the next cell; false once the walk leaves the cell grid.
bool walkAdvance(inout CellWalk w) {
    int a = w.tNext.x <= w.tNext.y ? (w.tNext.x <= w.tNext.z ? 0 : 2) : (w.tNext.y <= w.tNext.z ? 1 : 2);
    w.c[a] += w.stepDir[a];
    w.tNext[a] += w.tDelta[a];
    walkBorder(w);
    return all(greaterThanEqual(w.c, ivec3(0))) && all(lessThan(w.c, ivec3(cellGrid())));
}

// Delta tracking over [t, tMax]: true with the collision's t and medium at
// the first real collision, false when the ray leaves the range.
bool freeFlight(vec3 oI, vec3 dI, float t, float tMax, inout uint rng, out float tHit, out vec4 medium) {
    CellWalk w = walkStart(oI, dI, t);
    for (;;) {
        float tEnd = min(walkExit(w), tMax);
        float m = majorant[cellIndex(uvec3(w.c))];
        if (m > 0.0) {
            uint pi = cellPage(w.c);
            uint e = page[pi];
            requests[pi] = 1u;
            uvec3 b = uvec3(w.c) / path.count.w;
            for (;;) {
                t -= log(1.0 - rand(rng)) / m;
                if (t >= tEnd) break;
                medium = mediumAt(oI + t * dI, e, b);
                if (rand(rng) * m < medium.a) {
                    tHit = t;
                    return true;
                }
            }
        }
        t = tEnd;
        if (t >= tMax || !walkAdvance(w)) return false;
    }
}

// Ratio tracking over [0, tMax]: an unbiased estimate of the transmittance,
// ended by Russian roulette once small.
float transmittance(vec3 oI, vec3 dI, float tMax, inout uint rng) {
    float T = 1.0, t = 0.0;
    CellWalk w = walkStart(oI, dI, 0.0);
    for (;;) {
        float tEnd = min(walkExit(w), tMax);
        float m = majorant[cellIndex(uvec3(w.c))];
        if (m > 0.0) {
            uint pi = cellPage(w.c);
            uint e = page[pi];
            requests[pi] = 1u;
            uvec3 b = uvec3(w.c) / path.count.w;
            for (;;) {
                t -= log(1.0 - rand(rng)) / m;
                if (t >= tEnd) break;
                T *= max(1.0 - mediumAt(oI + t * dI, e, b).a / m, 0.0);
                if (T < 0.05) {
                    if (rand(rng) < 0.5) return 0.0;
                    T *= 2.0;
                }
            }
        }
        t = tEnd;
        if (t >= tMax || !walkAdvance(w)) return T;
    }
}

// Henyey-Greenstein phase of the angle between two propagation directions.
float phaseHG(float cosTheta, float g) {
    float d = 1.0 + g * g - 2.0 * g * cosTheta;
    return (1.0 - g * g) / (4.0 * kPi * d * sqrt(d));
}

// A direction drawn from the phase about propagation direction d (pdf = the phase).
vec3 samplePhase(vec3 d, float g, inout uint rng) {
    float u1 = rand(rng), u2 = rand(rng);
    float cosTheta;
    if (abs(g) < 1e-3) {
        cosTheta = 1.0 - 2.0 * u1;
    } else {
        float s = (1.0 - g * g) / (1.0 - g + 2.0 * g * u1);
        cosTheta = clamp((1.0 + g * g - s * s) / (2.0 * g), -1.0, 1.0);
    }
    float sinTheta = sqrt(max(1.0 - cosTheta * cosTheta, 0.0)), phi = 2.0 * kPi * u2;
    vec3 t1 = normalize(abs(d.x) > 0.9 ? cross(d, vec3(0.0, 1.0, 0.0)) : cross(d, vec3(1.0, 0.0, 0.0)));
    vec3 t2 = cross(d, t1);
    return normalize(sinTheta * cos(phi) * t1 + sinTheta * sin(phi) * t2 + cosTheta * d);
}

// The map's texel holding world direction w (the lat-long convention of
// docs/rendering.md, "sh": polar angle from +y, azimuth from +x towards +z).
uint envTexel(vec3 w) {
    uint W = path.environment.x, H = path.environment.y;
    float theta = acos(clamp(w.y, -1.0, 1.0)), phi = atan(w.z, w.x);
    if (phi < 0.0) phi += 2.0 * kPi;
    uint j = min(uint(theta / kPi * float(H)), H - 1u), i = min(uint(phi / (2.0 * kPi) * float(W)), W - 1u);
    return j * W + i;
}

// The first k in [0, n) with env[base + k] > u (a cumulative table ending in 1).
uint envSearch(uint base, uint n, float u) {
    uint lo = 0u, hi = n - 1u;
    while (lo < hi) {
        uint mid = (lo + hi) / 2u;
        if (env[base + mid] > u) hi = mid;
        else lo = mid + 1u;
    }
    return lo;
}

// A direction drawn from the map's distribution: a row, a texel in it, then
// uniformly in azimuth and cos(polar angle) inside the texel. Out: its texel.
vec3 sampleEnvironment(inout uint rng, out uint texel) {
    uint W = path.environment.x, H = path.environment.y;
    uint j = envSearch(5u * W * H, H, rand(rng));
    uint i = envSearch(4u * W * H + j * W, W, rand(rng));
    texel = j * W + i;
    float phi = 2.0 * kPi * (float(i) + rand(rng)) / float(W);
    float c0 = cos(kPi * float(j) / float(H)), c1 = cos(kPi * float(j + 1u) / float(H));
    float cosTheta = mix(c0, c1, rand(rng)), sinTheta = sqrt(max(1.0 - cosTheta * cosTheta, 0.0));
    return vec3(sinTheta * cos(phi), cosTheta, sinTheta * sin(phi));
}

vec3 envRadiance(uint texel) { return vec3(env[4u * texel], env[4u * texel + 1u], env[4u * texel + 2u]); }
float envDensity(uint texel) { return env[4u * texel + 3u]; }

// The power heuristic's weight of a strategy of density a against one of b.
float powerWeight(float a, float b) { return a * a / (a * a + b * b); }

void main() {
    uvec2 pix = gl_GlobalInvocationID.xy + uvec2(0u, frame.tile.x);
    uint W = frame.image.x, H = frame.image.y;
    if (pix.x >= W || pix.y >= H || gl_GlobalInvocationID.y >= frame.tile.y) return;
    uint outIndex = gl_GlobalInvocationID.y * W + pix.x;

    vec3 o0, d0;
    cameraRay(pix, o0, d0);
    vec3 oI0 = indexPoint(o0), dI0 = indexVector(d0);
    float tNear, tFar;
    if (!intersectBox(oI0, dI0, tNear, tFar)) {
        outColor[outIndex] = vec4(0.0);
        outSamples[outIndex] = 0u;
        return;
    }
    float g = path.phase.x;
    vec3 sum = vec3(0.0);
    float hits = 0.0;
    uint spp = path.count.x, bounces = path.count.y;
    // This pass's share of the samples (Technique::framePasses).
    uint pass = frame.tile.z, perPass = (spp + frame.tile.w - 1u) / frame.tile.w;
    for (uint s = pass * perPass; s < min(spp, (pass + 1u) * perPass); ++s) {
        uint rng = pcgHash(pcgHash(pcgHash(pix.x + 7919u * path.count.z) ^ pix.y) ^ s);
        vec3 d = d0, oW = o0, oI = oI0, dI = dI0;
        float t0 = tNear, t1 = tFar;
        vec3 beta = vec3(1.0), L = vec3(0.0);
        float phasePdf = 0.0;  // the density of the phase sample that chose d
        for (uint vertex = 0u;; ++vertex) {
            float t;
            vec4 medium;
            if (!freeFlight(oI, dI, t0, t1, rng, t, medium)) {
                // Escaped after scattering: the environment.
                if (vertex > 0u) {
                    if (kEnvironmentMap) {
                        uint k = envTexel(d);
                        float w = path.environment.z != 0u ? powerWeight(phasePdf, envDensity(k)) : 1.0;
                        L += beta * envRadiance(k) * w;
                    } else {
                        L += beta * frame.ambient.rgb * frame.material.x;
                    }
                }
                break;
            }
            if (vertex == 0u) hits += 1.0;
            if (vertex == bounces) break;  // no further scattering event allowed
            beta *= medium.rgb;
            vec3 p = oI + t * dI, xW = oW + t * d;
            // Next-event estimation of every light (irradiance 4 pi Ll).
            for (uint i = 0u; i < frame.image.w; ++i) {
                vec3 wl = -lights[i].position.xyz;  // directional: towards the light, unit (host)
                float reach = 3.0e38, spread = lights[i].color.w;
                if (lights[i].position.w != 0.0) {
                    vec3 toLight = lights[i].position.xyz - xW;
                    reach = length(toLight);
                    if (reach < 1e-6 && spread == 0.0) continue;  // a point light at the collision
                    wl = toLight / max(reach, 1e-30);
                }
                if (spread > 0.0) {
                    // An area light (illumination::Light::spread): a direction
                    // drawn uniformly from the cone it subtends, its intensity
                    // spread evenly over it. A sphere: the cone from here (from
                    // inside, every direction, unoccluded), the shadow ray to
                    // its near surface.
                    bool sphere = lights[i].position.w != 0.0;
                    float c = !sphere ? cos(spread) : reach > spread ? sqrt(1.0 - (spread / reach) * (spread / reach)) : -1.0;
                    float cosTheta = 1.0 - rand(rng) * (1.0 - c), phi = 2.0 * kPi * rand(rng);
                    float sinTheta = sqrt(max(1.0 - cosTheta * cosTheta, 0.0));
                    vec3 t1 = normalize(abs(wl.x) > 0.9 ? cross(wl, vec3(0.0, 1.0, 0.0)) : cross(wl, vec3(1.0, 0.0, 0.0)));
                    vec3 axis = wl;
                    wl = normalize(sinTheta * cos(phi) * t1 + sinTheta * sin(phi) * cross(axis, t1) + cosTheta * axis);
                    if (sphere) {
                        float b = dot(wl, lights[i].position.xyz - xW);
                        reach = reach > spread ? b - sqrt(max(b * b - reach * reach + spread * spread, 0.0)) : 0.0;
                    }
                }
                vec3 dl = indexVector(wl);
                float tn, tf;
                float Tl = intersectBox(p, dl, tn, tf) ? transmittance(p, dl, min(tf, reach), rng) : 1.0;
                L += beta * lights[i].color.rgb * (4.0 * kPi * phaseHG(dot(wl, d), g)) * Tl;
            }
            // ... and of the map: a direction drawn from it, weighted against
            // the phase sample that could have found the same direction.
            if (kEnvironmentMap && path.environment.z != 0u) {
                uint k;
                vec3 we = sampleEnvironment(rng, k);
                float pe = envDensity(k), f = phaseHG(dot(we, d), g);
                vec3 de = indexVector(we);
                float tn, tf;
                float Te = intersectBox(p, de, tn, tf) ? transmittance(p, de, tf, rng) : 1.0;
                L += beta * envRadiance(k) * (f / pe * powerWeight(pe, f) * Te);
            }
            // Russian roulette once the path has scattered a few times.
            if (vertex >= 3u) {
                float q = clamp(max(beta.r, max(beta.g, beta.b)), 0.05, 1.0);
                if (rand(rng) >= q) break;
                beta /= q;
            }
            vec3 dNext = samplePhase(d, g, rng);
            phasePdf = phaseHG(dot(dNext, d), g);
            d = dNext;
            dI = indexVector(d);
            oI = p;
            oW = xW;
            float tn;
            if (!intersectBox(oI, dI, tn, t1)) t1 = 0.0;  // on the box's surface, leaving it
            t0 = 0.0;
        }
        sum += L;
    }
    vec4 mean = vec4(sum, hits) / float(spp);
    outColor[outIndex] = pass == 0u ? mean : outColor[outIndex] + mean;
    outSamples[outIndex] = pass == 0u ? samplesTaken : outSamples[outIndex] + samplesTaken;
}
