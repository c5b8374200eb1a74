#!/usr/bin/env python3
"""Mutation evidence for the main claims (docs/testing.md): each mutation
breaks one feature and the test that guards the claim must then fail.
Shader mutations edit a copy of shaders/, compiled with glslangValidator and
loaded through SVI_SHADER_DIR (no rebuild). Host mutations (repository
paths, not under shaders/) edit the source in place, rebuild the test binary, run it,
and restore the file and the binary, whatever happens. Prints one markdown
row per mutation; exits 1 when a mutation survives (its test still passes)
or does not apply.

    python3 tests/mutations/mutations.py build [NAME ...]
"""
import os, shutil, subprocess, sys, tempfile

# name, claim, file (under shaders/, or a repository path), text, replacement, test binary, gtest filter
MUTATIONS = [
    ("segment", "the last segment is shorter (box depth no multiple of the step)", "raycast.glsl",
     "seg = min(dt, len - s0);", "seg = dt;",
     "svi_render_tests", "Analytic.HomogeneousBoxUnderObliqueRays"),
    ("mirror", "the camera's image is not mirrored", "common.glsl",
     "d = normalize(frame.forward.xyz + sx * frame.right.xyz", "d = normalize(frame.forward.xyz - sx * frame.right.xyz",
     "svi_render_tests", "Analytic.CameraProjectsKnownPoints"),
    ("jitter", "CPU reference agreement: samples sit at the documented jittered offsets", "raycast.glsl",
     "t = tNear + s0 + j * seg;", "t = tNear + s0 + 0.5 * seg;",
     "svi_render_tests", "Table/ReferenceAgreement.PerChannel/phantom_ea_L0"),
    ("delta-ref", "CPU reference agreement: sigma_t per delta_ref, not per unit length", "raycast.glsl",
     "float sigma = sigmaT(rgba.a, deltaRef);", "float sigma = sigmaT(rgba.a, 1.0);",
     "svi_render_tests", "Table/ReferenceAgreement.PerChannel/lobb_aniso_ea_L0"),
    ("gradient", "CPU reference agreement: the gradient goes to world through A^-T", "common.glsl",
     "return vec3(dot(frame.gradientToWorld[0].xyz, g), dot(frame.gradientToWorld[1].xyz, g),\n                dot(frame.gradientToWorld[2].xyz, g));",
     "return g;",
     "svi_render_tests", "Table/ReferenceAgreement.PerChannel/lobb_rotated_phong_L0"),
    # One segment too many after a skip is an equivalent mutant: the brick
    # after an invisible one is transparent by the neighbourhood rule (its
    # range is part of the invisible brick's). Jumping 80 segments (40 voxels,
    # more than a 16^3 brick) past the exit is not.
    ("skip", "empty-space skipping changes nothing", "raycast.glsl",
     "k = max(k + 1u, uint(max(floor((tExit - tNear) / dt), 0.0)));",
     "k = max(k + 1u, uint(max(floor((tExit - tNear) / dt), 0.0)) + 80u);",
     "svi_render_tests", "Table/ReferenceAgreement.PerChannel/sparse_ea_L0"),
    # Shifting every slot alike keeps bricked and dense equal (both wrong):
    # the reference sees it.
    ("slot", "samples land on the voxel centres of their slot", "common.glsl",
     "vec3 u = clamp(((p - bs.c) * bs.invS - bs.blB) + 1.0,", "vec3 u = clamp(((p - bs.c) * bs.invS - bs.blB) + 0.5,",
     "svi_render_tests", "Table/ReferenceAgreement.PerChannel/phantom_ea_L0"),
    ("lao-lattice-texel", "lao: a coarser cache's texel holds A at the centre of its voxels", "slot_pass.glsl",
     "sp * (vec3(u) - 1.0) + 0.5 * (sp - 1.0)", "sp * (vec3(u) - 1.0)",
     "svi_render_tests", "Lao.CoarserTexelGridsMatchTheReferenceAtTheirTexels"),
    ("lao-lattice-frame", "lao: the frame interpolates a coarser cache on its lattice", "techniques/lao.glsl",
     "SlotCell c = kLaoSpacing == 1u ? cell : latticeCell(", "SlotCell c = true ? cell : latticeCell(",
     "svi_render_tests", "Lao.CoarserTexelGridsMatchTheReferenceAtTheirTexels"),
    ("lao-lattice-read", "lao: a coarse texel is computed wherever a visible sample's lattice cell holds it", "slot_pass.glsl",
     "ivec3 cLo = clamp(sp / 2 + sp * (j - 2) - 1,", "ivec3 cLo = clamp(sp / 2 + sp * (j - 1),",
     "svi_render_tests", "RenderGpu.SubBlockSkipChangesOnlyTheSamplesTaken"),
    ("lao-far-ledger", "lao --ao-far: the far field's image is in the ledger", "illumination/slot_cache.cpp",
     "auto held = v.memory->reserve(imageBytes, owner);", "auto held = v.memory->reserve(0, owner);",
     "svi_render_tests", "Lao.FarFieldIsHeldInTheLedger"),
    ("lao-progressive-steps", "lao and sh progressive: 4x the directions in each frame, from a quarter or fewer", "illumination/slot_cache.cpp",
     "while (counts.back() / 4 >= 4);", "while (false);",
     "svi_render_tests", "Lao.ProgressiveCacheRefinesOverFrames"),
    ("lao-progressive-frames", "svi render --ao-progressive draws every step of the refinement", "illumination/lao.cpp",
     "return tp.ao.progressive ? uint32_t(progressiveDirections(tp.ao.directions).size()) : 1;",
     "return tp.ao.progressive ? 2u : 1;",
     "svi_cli_tests", "RenderOptions.ProgressiveLaoRendersEveryStepOfItsRefinement"),
    ("pwi-pass-seconds", "pwi: each update pass's seconds are reported", "illumination/pwi.cpp",
     'passes_.push_back({"chains", light_.compute(v, chainPass, lightTodo, tp.keepCacheValues, fileKey)});',
     "light_.compute(v, chainPass, lightTodo, tp.keepCacheValues, fileKey);",
     "svi_render_tests", "Pwi.UpdatesOnLightChangeOnly"),
    ("pwi-sweep-used", "pwi: a streaming pool takes T_l from the light sweep", "illumination/pwi.cpp",
     "        if (v.streaming) {", "        if (false) {",
     "svi_render_tests", "Pwi.StreamingPoolTakesTheLightFromTheSweep"),
    ("pwi-sweep-upstream", "pwi light sweep: a chain ends in the T_l of the neighbour nearer the light", "pwi_sweep.comp",
     "vec4 tail = trilinearTexels(c, p - (vec3(above) - vec3(below)) * B);", "vec4 tail = vec4(1.0, vec3(0.0));",
     "svi_render_tests", "Pwi.StreamingPoolTakesTheLightFromTheSweep"),
    ("pwi-sweep-order", "pwi light sweep: bricks nearer the light first", "illumination/pwi.cpp",
     "walk.direction = std::array<double, 3>{-dq.x, -dq.y, -dq.z};", "walk.direction = std::array<double, 3>{dq.x, dq.y, dq.z};",
     "svi_render_tests", "Pwi.StreamingPoolTakesTheLightFromTheSweep"),
    ("pwi-sweep-point-order", "pwi light sweep: outwards from a point light", "illumination/pwi.cpp",
     "    if (point_)\n        walk.order =", "    if (false)\n        walk.order =",
     "svi_render_tests", "Pwi.TheSweepTakesPointLightsAndInScattering"),
    ("pwi-sweep-scatter-tail", "pwi light sweep: the in-scattered light of the chain's tail, attenuated", "pwi_sweep.comp",
     "            S += T * tail.yzw;\n", "",
     "svi_render_tests", "Pwi.TheSweepTakesPointLightsAndInScattering"),
    ("lao-walk", "lao in a streaming pool: each brick's A from its own neighbourhood in the store", "illumination/lao.cpp",
     "const bool walk = v.streaming && v.hostCache", "const bool walk = false && v.hostCache",
     "svi_render_tests", "Lao.StreamingPoolWalksEachBricksNeighbourhood"),
    ("walk-order-key", "walkBricks: a caller's order key sorts the walk", "streaming/brick_walk.cpp",
     "std::function<double(const sparse::BrickKey&)> along = o.order;",
     "std::function<double(const sparse::BrickKey&)> along;",
     "svi_streaming_tests", "BrickWalk.AnOrderKeySortsTheWalk"),
    ("stats-pass-seconds", "--stats: cache.pass_seconds holds each pass's seconds", "tools/svi/cmd_render.cpp",
     '{"pass_seconds", passes}', '{"pass_seconds", nlohmann::json::object()}',
     "svi_cli_tests", "RenderOptions.StatsGiveEachUpdatePassItsTime"),
    ("quality-errors-add", "lao --quality auto: its knobs' errors add", "render/quality.cpp",
     "c.error = fit.errorsAdd ? sumErrors : std::sqrt(e2);", "c.error = std::sqrt(e2);",
     "svi_render_tests", "QualityChoice.ErrorsThatAddGetTheSettingTheirSumAllows"),
    ("lao-far-field", "lao: beyond --ao-far the rays sample the coarser level", "ao_update.comp",
     "vec4 medium = far ? vec4(0.0, 0.0, 0.0, farOpacity(q))", "vec4 medium = false ? vec4(0.0, 0.0, 0.0, farOpacity(q))",
     "svi_render_tests", "Lao.FarZoneSamplesTheCoarserLevel"),
    ("lao-far-centres", "lao: the far field's voxels sit at the level's centres", "ao_update.comp",
     "vec3(frame.volumeDims.xyz) - 1.0) - 0.5 * (s - 1.0)) / s", "vec3(frame.volumeDims.xyz) - 1.0)) / s",
     "svi_render_tests", "Lao.FarZoneSamplesTheCoarserLevel"),
    ("path-irradiance", "path: single scattering reaches the shadow-ray integral (irradiance 4 pi Ll)", "path_trace.comp",
     "(4.0 * kPi * phaseHG(dot(wl, d), g))", "(4.0 * phaseHG(dot(wl, d), g))",
     "svi_render_tests", "Path.SingleScatteringConvergesToTheShadowRayIntegral"),
    ("path-ratio", "path: ratio tracking estimates the light's transmittance", "path_trace.comp",
     "T *= max(1.0 - mediumAt(oI + t * dI, e, b).a / m, 0.0);",
     "T *= max(1.0 - 0.9 * mediumAt(oI + t * dI, e, b).a / m, 0.0);",
     "svi_render_tests", "Path.SingleScatteringConvergesToTheShadowRayIntegral"),
    ("path-environment", "path: white furnace (the environment only after a scattering event)", "path_trace.comp",
     "if (vertex > 0u) {", "{",
     "svi_render_tests", "Path.WhiteFurnaceKeepsEnergy"),
    ("path-seed", "path: the seed chooses the random numbers", "path_trace.comp",
     "pcgHash(pix.x + 7919u * path.count.z)", "pcgHash(pix.x)",
     "svi_render_tests", "Path.SeedsAreReproducible"),
    ("path-majorant", "path: majorants bound sigma_t (delta tracking reaches exp(-sigma_t L))", "illumination/path.cpp",
     "/ deltaRef * 1.001);", "/ deltaRef * 0.8);",
     "svi_render_tests", "Path.HomogeneousBoxTransmittance"),
    ("sh-basis", "sh: the shader's SH basis is the reference's (point lights)", "sh_common.glsl",
     "0.4886025119029199 * y, 0.4886025119029199 * z", "0.4886025119029199 * x, 0.4886025119029199 * z",
     "svi_render_tests", "Sh.CacheAndImageMatchTheReference"),
    ("sh-weight", "sh: the projection's quadrature weight 4 pi / N", "sh_visibility.comp",
     "float norm = sh.ray.w / sh.cache.scale.x;", "float norm = 1.0 / sh.cache.scale.x;",
     "svi_render_tests", "Sh.HomogeneousMediumHasTheClosedForm"),
    ("sh-chain", "sh: the global chain steps by the local radius", "sh_visibility.comp",
     "vec3 step = dq * sh.ray.x;", "vec3 step = dq * sh.ray.x * 2.0;",
     "svi_render_tests", "Sh.HomogeneousMediumHasTheClosedForm"),
    ("sh-footprint", "sh: at spacing > 1 rays start over the texel's footprint", "sh_visibility.comp",
     "vec3 q = sp > 1.0 ?", "vec3 q = false ?",
     "svi_render_tests", "Sh.CacheAndImageMatchTheReference"),
    ("sh-cell", "sh: shading finds the coarse texels of its sample", "sh_common.glsl",
     "vec3 c = (u - 1.0 - 0.5 * (s - 1.0)) / s + 1.0;", "vec3 c = (u - 1.0) / s + 1.0;",
     "svi_render_tests", "Sh.CacheAndImageMatchTheReference"),
    ("sh-light", "sh: a directional light projects as irradiance 4 pi Ll", "illumination/sh.cpp",
     "L[k] += 4 * std::numbers::pi * l.color * y[k];", "L[k] += l.color * y[k];",
     "svi_render_tests", "Sh.CacheAndImageMatchTheReference"),
    ("sh-reproject", "sh: a light change re-projects the light only", "illumination/sh.cpp",
     "if (!sameVisibility(p, params_)) {", "if (true) {",
     "svi_render_tests", "Sh.LightChangesReprojectOnlyAndCachesAreAccounted"),
    ("sh-ledger", "sh: its caches are counted in the --memory ledger", "illumination/slot_cache.cpp",
     "reservation_ = v.memory->reserve(bytes, owner_);", "reservation_ = v.memory->reserve(0, owner_);",
     "svi_budget_tests", "Budget.ShRendersAStoreSixteenTimesTheBudget"),
    ("ledger-atlas", "every device allocation is accounted in the ledger (allocations against the ledger)",
     "streaming/device_pool.cpp",
     'need(*deviceMemory_, layout.totalBytes(), "device atlas");',
     'need(*deviceMemory_, layout.totalBytes() / 2, "device atlas");',
     "svi_budget_tests", "Budget.OutsideAt32And64MiB"),
    ("page-blend", "page table: blend bits follow every change, on the -side neighbours too", "streaming/brick_pool.cpp",
     "lo[a] = lo[a] > 0 ? lo[a] - 1 : 0;", "lo[a] = lo[a];",
     "svi_render_tests", "BrickPool.StreamedPageTableFollowsTheDocumentedRule"),
    ("page-ancestor", "page table: an entry uses the finest resident ancestor of its target", "streaming/brick_pool.cpp",
     "for (uint32_t l = t; l < levels_ + 1; ++l) {", "for (uint32_t l = t + 1; l < levels_ + 1; ++l) {",
     "svi_render_tests", "BrickPool.StreamedPageTableFollowsTheDocumentedRule"),
    ("nrrd-endian", "real data import equals an independent decode of the file", "sparse/import_nrrd.cpp",
     "conv.swapBytes = bigEndian != hostIsBigEndian();", "conv.swapBytes = bigEndian == hostIsBigEndian();",
     "svi_sparse_tests", "ImportShared.HeadSqNrrdMultiFileInt16"),
    ("page-upload", "the sampled field follows the page table while a stream changes it", "streaming/device_pool.cpp",
     "if (changed) uploadPageTable();", "if (false) uploadPageTable();",
     "svi_streaming_tests", "Lod.SampledFieldIsContinuousAcrossLevels"),
    ("dicom-child", "a file GDCM aborts on is bad input, and svi goes on", "sparse/import_dicom.cpp",
     "const pid_t pid = ::fork();", "const pid_t pid = 0;",
     "svi_sparse_tests", "Dicom.FilesGdcmAbortsOnAreBadInputNamingThem"),
    ("cache-batch-fit", "a cache update's batches fit what the ledger has left",
     "illumination/slot_cache.cpp",
     "std::min(kMaxBatchBytes / (slotWords * 4), fits)", "kMaxBatchBytes / (slotWords * 4)",
     "svi_render_tests", "Lao.UpdateBatchesFitWhatTheLedgerHasLeft"),
    ("apron", "bricked equals dense (aprons come from the +side neighbours)", "streaming/brick_assembler.cpp",
     "int64_t hi = usable[a][2] ? dim - 1 :", "int64_t hi = false ? dim - 1 :",
     "svi_render_tests", "RenderGpu.BrickedEqualsDenseCopy"),
    # The store checks a brick twice (its chunk's checksum and its own), so
    # the mutation sits where a failed check is turned into a report.
    ("corrupt", "corrupt bricks are detected", "streaming/host_cache.cpp",
     "} catch (const CorruptBrick& e) {\n        error = e.what();",
     "} catch (const CorruptBrick& e) {\n        std::memset(slotData(s), 0, brickBytes_);",
     "svi_streaming_tests", "StreamingGpu.CorruptBricksRenderFromTheCoarserLevel"),
    # Zero sizes are refused twice (the importer's byte count and validate());
    # the mutation names the wrong field in the first.
    ("malformed", "malformed input is refused, naming the field", "sparse/byte_stream.cpp",
     'if (d == 0) throw InputError(file, field, "every size must be at least 1");',
     'if (d == 0) throw InputError(file, "size", "every size must be at least 1");',
     "svi_sparse_tests", "Malformed/*zero*"),
    # Writing in place of the unnamed file: a kill leaves a torn target.
    ("atomic-unnamed", "a killed conversion leaves the previous store or the whole new one", "sparse/atomic_file.cpp",
     "m.fd = ::open(m.folder.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0666);",
     "m.fd = ::open(m.target.c_str(), O_CREAT | O_TRUNC | O_RDWR | O_CLOEXEC, 0666);",
     "svi_sparse_tests", "CrashSafety.KilledConversionsLeaveThePreviousStoreOrTheWholeNewOne"),
    ("atomic-cleanup", "no partial file of a killed run survives the next run", "sparse/atomic_file.cpp",
     "if (!isPartialName(name)) continue;", "continue;",
     "svi_sparse_tests", "AtomicFile.KilledNamedWriterIsRemovedByTheNextRun"),
    ("atomic-lock", "a live writer's partial is never removed", "sparse/atomic_file.cpp",
     "if (::flock(fd, LOCK_EX | LOCK_NB) == 0 && ::fstat", "if (::fstat",
     "svi_sparse_tests", "AtomicFile.ALiveWritersPartialIsKept"),
    # The writer's own leaf encoding (sparse/blosc_leaf.cpp, store_writer.cpp).
    ("leaf-planes", "chunk grids hold each voxel's value at the grid's width, as OpenVDB reads it", "sparse/store_writer.cpp",
     "planes[b * n + e] = bytes[e * sizeof(T) + b];", "planes[b * n + e] = bytes[e * sizeof(T)];",
     "svi_sparse_tests", "Store.ChunkGridsHoldTheSourceValuesForOpenVDB"),
    ("leaf-sign", "chunk grids hold negative narrow integers widened with their sign", "sparse/store_writer.cpp",
     "high[e] = v[e] < 0 ? 0xFF : 0;", "high[e] = 0;",
     "svi_sparse_tests", "Store.ChunkGridsHoldTheSourceValuesForOpenVDB"),
    # What the shared liblz4 offers instead of the fast reset: a streaming
    # state (its byU32 table hashes otherwise).
    ("lz4-fast-reset", "one encoder for many leaves writes what blosc_compress_ctx writes for each", "sparse/blosc_leaf.cpp",
     "n = LZ4_compress_fast_extState_fastReset(lz4State_,",
     "n = LZ4_compress_fast_continue((LZ4_resetStream_fast(static_cast<LZ4_stream_t*>(lz4State_)), static_cast<LZ4_stream_t*>(lz4State_)),",
     "svi_sparse_tests", "BloscLeaf.OneEncoderForManyLeavesEqualsTheLibrary"),
    ("blosc-accel", "leaf frames are byte for byte what blosc_compress_ctx writes", "sparse/blosc_leaf.cpp",
     "constexpr int kAcceleration = 1;", "constexpr int kAcceleration = 2;",
     "svi_sparse_tests", "BloscLeaf.EqualsTheLibrarysFramesForEveryKindOfLeaf"),
    ("histogram-edge", "an integer voxel lands in the bin docs/store-format.md gives it", "sparse/store_writer.cpp",
     "edge_[i] = (uint64_t(i) * span_ + kHistogramBins - 1) / kHistogramBins;", "edge_[i] = (uint64_t(i) * span_) / kHistogramBins;",
     "svi_sparse_tests", "Store.BrickHistogramsFollowTheDocumentedRule"),
    ("tiff-chain", "a TIFF cut between pages is refused, not read as a shorter stack", "sparse/import_tiff.cpp",
     "        if (!tLastTiffMessage.empty())\n            throw InputError(path, \"pages\", \"the chain",
     "        if (false)\n            throw InputError(path, \"pages\", \"the chain",
     "svi_sparse_tests", "Tiff.MalformedPagesAreRefusedNamingTheField"),
    ("path-passes", "path: many samples per pixel average like few (passes under lavapipe's loop limit)", "illumination/path.cpp",
     "static constexpr uint32_t kSamplesPerPass = 8;", "static constexpr uint32_t kSamplesPerPass = 1u << 20;",
     "svi_render_tests", "Path.ManySamplesPerPixelAverageLikeFewBatches"),
    ("value-unit", "float data spanning +-3e38 renders (shader values over a power of two)", "render/renderer.cpp",
     "valueUnit_ = largest > 0 && std::isfinite(largest) ? std::exp2(std::ceil(std::log2(largest))) : 1.0;",
     "valueUnit_ = 1.0;",
     "svi_stability_tests", "Stability.ExtremeDataValues"),
    ("rmse-alpha", "svi bench's relative RMSE is over the colour channels only", "render/image_compare.cpp",
     "if (i % 4 == 3) continue;  // alpha", "if (false) continue;  // alpha",
     "svi_render_tests", "ImageCompare.RelativeRmseHasItsDefinition"),
    ("quality-solve", "--quality auto reaches its target without overdoing it", "render/quality.cpp",
     "const double e = k.error(c.values[i]);",
     "const double e = 0.5 * k.error(c.values[i]);",
     "svi_render_tests", "Quality.AutoReachesTheTargetErrorWithoutOverdoingIt"),
    ("quality-time", "--quality auto --time gives the most accurate setting predicted to fit", "render/quality.cpp",
     "fit, [&](const Candidate& c) { return c.seconds <= seconds; },",
     "fit, [&](const Candidate& c) { return c.seconds <= 2 * seconds; },",
     "svi_render_tests", "QualityChoice.ATimeTargetGetsTheMostAccurateSettingPredictedToFit"),
    ("quality-cost", "--quality auto's time model follows the probes", "render/quality.cpp",
     "for (double q = 0; q <= 4.0001; q += 0.05) {", "for (double q = 4; q <= 4.0001; q += 0.05) {",
     "svi_render_tests", "Quality.TheTimeModelFollowsTheProbes"),
    ("path-noise", "--quality auto for path: its error is its noise, from two seeds", "render/quality.cpp",
     "b.params.path.seed = a.params.path.seed + 1;", "b.params.path.seed = a.params.path.seed;",
     "svi_render_tests", "Quality.PathChoosesItsSamplesFromItsNoise"),
    ("progressive-variance", "path --target-error: the error estimate is the variance of the mean", "render/progressive.cpp",
     "v += std::max(0.0, sumSq[p * 4 + c] / B - m * m) * B / (B - 1) / B;",
     "v += std::max(0.0, sumSq[p * 4 + c] / B - m * m) * B / (B - 1);",
     "svi_render_tests", "Path.TargetErrorIsReachedAndItsEstimateHonest"),
    ("dicom-list", "a DICOM series given as files: each must be a DICOM image of it", "sparse/import_dicom.cpp",
     "return openSeries(files.front(), files, false, opts);", "return openSeries(files.front(), files, true, opts);",
     "svi_sparse_tests", "Dicom.AListOfFilesIsTheSeriesItsFolderIs"),
    ("majorant-tightness", "path: the majorants' tightness is each brick's mean sigma_t over its majorant", "illumination/path.cpp",
     "sum += c * -std::log1p(-std::min(v.opacity(value), kAlphaMax)) / deltaRef;",
     "sum += c * -std::log1p(-std::min(v.maxOpacity(stats->min, stats->max), kAlphaMax)) / deltaRef;",
     "svi_render_tests", "Path.MajorantTightnessIsReported"),
    ("majorant-cells", "path: a cell's majorant bounds the voxels interpolation reaches beyond it", "illumination/path.cpp",
     "hi[a] = int64_t(std::floor((std::floor(std::max(q1, 0.0)) + 1) / C));",
     "hi[a] = lo[a];",
     "svi_render_tests", "Path.SingleScatteringConvergesToTheShadowRayIntegral"),
    ("env-importance", "path: the environment map is importance-sampled", "illumination/path.cpp",
     "envHasLight_ ? 1u : 0u, 0}};", "0u, 0}};",
     "svi_render_tests", "Path.MapAndPointLightConvergeToTheShadowRayIntegral"),
    # Drawing cos(theta) or theta uniformly inside a texel is a near-equivalent
    # mutant (the two densities average alike over the texel); drawing the
    # rows uniformly, not by their share of the light, is not.
    ("env-density", "path: the map's directions are drawn with the density the estimate divides by", "path_trace.comp",
     "uint j = envSearch(5u * W * H, H, rand(rng));", "uint j = min(uint(rand(rng) * float(H)), H - 1u);",
     "svi_render_tests", "Path.MapAndPointLightConvergeToTheShadowRayIntegral"),
    ("env-mis", "path: the map's two strategies are weighted to sum to one", "path_trace.comp",
     "float w = path.environment.z != 0u ? powerWeight(phasePdf, envDensity(k)) : 1.0;", "float w = 1.0;",
     "svi_render_tests", "Path.WhiteFurnaceUnderAMap"),
    ("point-light-reach", "path: a point light's shadow ray ends at the light", "path_trace.comp",
     "transmittance(p, dl, min(tf, reach), rng)", "transmittance(p, dl, tf, rng)",
     "svi_render_tests", "Path.MapAndPointLightConvergeToTheShadowRayIntegral"),
    ("export-tf", "svi export --tf writes the extinction svi renders", "tools/svi/cmd_export.cpp",
     "0.999999)) / deltaRef);", "0.999999)));",
     "svi_sparse_tests", "ExportCli.ExtinctionUnderATransferFunction"),
    ("dicom-preamble", "a DICOM file without the Part 10 preamble is not read", "sparse/import_dicom.cpp",
     "if (!Part10Walk(path).check()) return std::nullopt;", "Part10Walk(path).check();",
     "svi_sparse_tests", "Dicom.FilesWithoutThePreambleAreNotRead"),
    ("path-time-rises", "--quality auto for path: noise in the probes' times cannot make samples free", "render/quality.cpp",
     "if (mustRise && B <= 0) {", "if (false) {",
     "svi_render_tests", "QualityChoice.PathsTimeGrowsWithItsSamplesWhateverTheNoise"),
    ("exr-scene", "the EXR header describes the scene in numbers", "tools/svi/cmd_render.cpp",
     '{"svi:camera:eye", v3(c.eye)},', '{"svi:camera:eye", v3(c.target)},',
     "svi_cli_tests", "RenderExrHeader.DescribesTheSceneInNumbers"),
    ("lod-tolerance", "--lod-tolerance leaves coarse only what the image does not need", "streaming/lod.cpp",
     "if (rq.tolerance > 0 && queued + stuck <= rq.tolerance * sel.topGain) break;",
     "if (rq.tolerance > 0 && queued + stuck <= 20 * rq.tolerance * sel.topGain) break;",
     "svi_streaming_tests", "Lod.ToleranceLeavesCoarseWhatTheImageDoesNotNeed"),
    ("export-offset", "an exported level's voxels sit where the store puts them", "sparse/export.cpp",
     "double(1u << r.level)));", "double(1u << r.level) * 1.01));",
     "svi_sparse_tests", "Export.NormalizedLevelOneRegion"),
    ("export-sparse", "an exported grid is as sparse as the store", "sparse/export.cpp",
     "if (v == info.background) continue;", "if (false) continue;",
     "svi_sparse_tests", "Export.VdbGridHoldsTheVoxelsWhereTheStorePutsThem"),
    ("bands", "a frame in bands of rows equals one dispatch", "raycast.glsl",
     "uvec2 pix = gid + uvec2(0u, frame.tile.x);", "uvec2 pix = gid;",
     "svi_render_tests", "RenderGpu.BandsOfRowsEqualOneDispatch"),
    ("requests", "streamed equals resident (rays ask for the bricks they enter)", "raycast.glsl",
     "            requests[pi] = 1u;\n            lastPage = pi;", "            requests[pi] = 0u;\n            lastPage = pi;",
     "svi_streaming_tests", "StreamingGpu.ConvergedStreamEqualsResidentImage"),
    ("one-level-request", "a store of one level streams (rays ask for visible bricks with nothing resident)",
     "raycast.glsl", "if ((e & kPageVisibleBit) != 0u && !resident) requests[pi] = 1u;", "",
     "svi_streaming_tests", "StreamingGpu.AStoreOfOneLevelStreamsToo"),
    ("blend", "the field is continuous across levels", "common.glsl",
     "return v + sum / wsum;", "return v + 0.5 * sum / wsum;",
     "svi_streaming_tests", "Lod.SampledFieldIsContinuousAcrossLevels"),
    ("ao-cancel", "lao cache equals its reference (no 32-bit cancellation)", "ao_update.comp",
     "float absorbed = x < 1e-3 ? x * (1.0 - 0.5 * x) : 1.0 - tr;\n        lit += T * (x < 1e-3 ? seg * (1.0 - 0.5 * x) : absorbed / sigma);",
     "float absorbed = 1.0 - tr;\n        lit += T * (x <= 0.0 ? seg : absorbed / sigma);",
     "svi_render_tests", "Lao.CacheAndImageMatchTheReference"),
    ("ao-form", "lao's Dirac form is the transmittance at R", "ao_update.comp",
     "sum += ao.count.z == kAoDirac ? T : lit / (R - a);", "sum += lit / (R - a);",
     "svi_render_tests", "Lao.HomogeneousMediumHasTheClosedForm"),
    ("lao-lights", "lao adds the gradient lights' diffuse and specular terms to La A", "techniques/lao.glsl",
     "radiance += gradientLights(pIndex, xWorld, toEye);",
     "radiance += 0.5 * gradientLights(pIndex, xWorld, toEye);",
     "svi_render_tests", "Lao.GradientLightsMatchTheReference"),
    ("dicom-frame", "a multi-frame DICOM file's frames are its slices", "sparse/import_dicom.cpp",
     "pixels.data() + size_t(f) * frameBytes + done", "pixels.data() + done",
     "svi_sparse_tests", "Dicom.AMultiFrameFileReadsAsItsSeries"),
    ("lao-progressive", "lao --ao-progressive: the coarse first cache is refined in the next frame",
     "illumination/lao.cpp", "if (!refinements_.empty()) {", "if (false) {",
     "svi_render_tests", "Lao.ProgressiveCacheRefinesOverFrames"),
    ("pwi-point-chain", "pwi: a point light's chain ends at the light", "pwi_chain.comp",
     "n < links && insideVolume(q)", "insideVolume(q)",
     "svi_render_tests", "Pwi.PointLightChainsApproachTheShadowRays"),
    ("pwi-point-segment", "pwi: a point light's last segment ends at the light", "ao_update.comp",
     "float R = min(ao.ray.y, dist), T;", "float R = ao.ray.y, T;",
     "svi_render_tests", "Pwi.HomogeneousMediumHasTheClosedForm"),
    ("pwi-phase", "pwi: the Henyey-Greenstein phase of the light's angle to the view", "techniques/pwi.glsl",
     "2.0 * g * dot(travel, toEye)", "2.0 * g * dot(-travel, toEye)",
     "svi_render_tests", "Pwi.HenyeyGreensteinPhaseMatchesTheReference"),
    ("pwi-scatter-chain", "pwi: the in-scattered light is the shadow ray's emission composited towards x",
     "pwi_chain.comp", "if (kSlotRgba != 0u) S += T * seg.yzw;", "if (kSlotRgba != 0u) S += seg.yzw;",
     "svi_render_tests", "Pwi.InScatteringIsTheShadowRaysEmission"),
    ("pwi-scatter-segment", "pwi: a segment's emission is attenuated on its way back to x", "ao_update.comp",
     "if (kSlotRgba != 0u) E += T * absorbed * medium.rgb;", "if (kSlotRgba != 0u) E += absorbed * medium.rgb;",
     "svi_render_tests", "Pwi.InScatteringIsTheShadowRaysEmission"),
    ("cache-key-tf", "a cache file's key covers the transfer function", "render/renderer.cpp",
     "digestAppend(illumination::kDigestStart, texels.data(), texels.size() * sizeof(float));",
     "kDigestStart;",
     "svi_render_tests", "CacheReuse.ChangedInputsComputeAgain"),
    ("cache-key-light", "a cache file's key covers pwi's light", "illumination/pwi.cpp",
     'point_ ? "point light at" : "light towards", where_.x, where_.y, where_.z);', '"light", 0.0, 0.0, 0.0);',
     "svi_render_tests", "CacheReuse.ChangedInputsComputeAgain"),
    ("cache-load", "bricks loaded from a cache file are the computed ones", "illumination/slot_cache.cpp",
     "for (uint32_t l = 0; l < format_.layers; ++l) images_[l].copy(cb, upload, copies[l]);", "(void)cb;",
     "svi_render_tests", "CacheReuse.SecondRunLoadsEveryBrickAndRendersTheSameImage"),
    ("cache-crc", "a damaged cache record is refused", "illumination/cache_file.cpp",
     "if (sparse::format::checksum(stored.data(), stored.size()) != it->second.crc)", "if (false)",
     "svi_render_tests", "CacheFile.DamageIsRefusedNamingTheField"),
    ("phong-stencil-slot", "phong: a gradient sample past the brick's last voxel reads the neighbouring slot", "common.glsl",
     "hi = local[a] < B ? cell.i0 + 2 * ea : same ? there + 2 * ea : cell.i0 + ea;", "hi = local[a] < B ? cell.i0 + 2 * ea : cell.i0 + ea;",
     "svi_render_tests", "Table/ReferenceAgreement.PerChannel/phantom_phong_L0"),
    ("phong-stencil-low", "phong: above level 0 a gradient sample before the slot's first voxel reads the neighbouring slot", "common.glsl",
     "lo = local[a] > 0 ? cell.i0 - ea : same ? there - ea : cell.i0;", "lo = local[a] > 0 ? cell.i0 - ea : cell.i0;",
     "svi_render_tests", "Table/ReferenceAgreement.PerChannel/phantom_phong_L1"),
    ("phong-stencil-weights", "phong: the six gradient cells share the sample's weights", "common.glsl",
     "g.x += -stencilOpacity(trilinear(cmx, t), shifted,", "g.x += -stencilOpacity(trilinear(cmx, t.yxz), shifted,",
     "svi_render_tests", "Table/ReferenceAgreement.PerChannel/lobb_aniso_phong_L0"),
    ("subblock-bit", "the ray caster skips the invisible sub-blocks and only those", "common.glsl",
     "uint bit = sb.x + kSubBlocks * (sb.y + kSubBlocks * sb.z);", "uint bit = sb.y + kSubBlocks * (sb.x + kSubBlocks * sb.z);",
     "svi_render_tests", "RenderGpu.SubBlockSkipChangesOnlyTheSamplesTaken"),
    ("subblock-footprint", "a sub-block's range covers the texels its cells interpolate", "streaming/device_pool.cpp",
     "hi[a] = b[a] == N - 1 ? B + 1 : (b[a] + 1) * S;", "hi[a] = b[a] == N - 1 ? B + 1 : (b[a] + 1) * S - (a == 0);",
     "svi_render_tests", "RenderGpu.SubBlockSkipChangesOnlyTheSamplesTaken"),
    ("subblock-exit", "a skip resumes before the next sub-block", "raycast.glsl",
     "uHi = vec3((sb + 1u) << subShift) - 0.5;", "uHi = vec3((sb + 1u) << subShift) + 1.5;",
     "svi_render_tests", "RenderGpu.SubBlockSkipChangesOnlyTheSamplesTaken"),
    ("lao-texels-read", "lao computes every cache texel a visible sample reads", "slot_pass.glsl",
     "lo = hi - uvec3(onEdge.x && u.x > 0u && u.x <= last * S,", "lo = hi - uvec3(false,",
     "svi_render_tests", "RenderGpu.SubBlockSkipChangesOnlyTheSamplesTaken"),
    ("sh-progressive", "sh --sh-progressive: the coarse first cache is refined in the next frame", "illumination/sh.cpp",
     "if (refinement) {", "if (false) {",
     "svi_render_tests", "Sh.ProgressiveCacheRefinesInTheNextFrame"),
    ("phong-voxel-centre", "phong --phong-gradient voxel: the cache holds the central differences at the voxel centres",
     "gradient_update.comp",
     "(32767.0 + 32767.0 * opacityDifferences(p0))", "(32767.0 + 32767.0 * opacityDifferences(p0 + 0.25))",
     "svi_render_tests", "Phong.GradientCacheHoldsTheReferenceDifferences"),
    ("phong-voxel-data", "phong voxel: the cache keeps each voxel's own atlas code beside its differences",
     "gradient_update.comp",
     "* int(frame.atlasLayout.z) + passTexel, 0).r", "* int(frame.atlasLayout.z) + passTexel + ivec3(1, 0, 0), 0).r",
     "svi_render_tests", "Phong.GradientCacheHoldsTheReferenceDifferences"),
    ("phong-voxel-texels-read", "phong voxel: every cache texel a visible sample reads is computed", "slot_pass.glsl",
     "!texelRead(s.x, i, edge) ? vec4(0.0)", "!texelRead(s.x, i + 1u, edge) ? vec4(0.0)",
     "svi_render_tests", "Phong.GradientCacheHoldsTheReferenceDifferences"),
    ("phong-voxel-weights", "phong voxel: the frame interpolates the cache with the data value's weights",
     "techniques/phong.glsl",
     "fetchTrilinear4(gradientCache, cell.i0, cell.t)", "fetchTrilinear4(gradientCache, cell.i0, vec3(0.5))",
     "svi_render_tests", "Table/ReferenceAgreement.PerChannel/lobb_rotated_phong_voxel_L0"),
    ("slot-reach", "streamed equals resident for lao and phong voxel (a slot is computed again when a neighbour arrives)",
     "illumination/slot_cache.cpp",
     "if (!streaming_ || (reach_[0] == 0 && reach_[1] == 0)) return 0;", "return 0;",
     "svi_budget_tests", "Budget.StreamedEqualsResidentWhenTheBudgetHoldsIt"),
    ("sh-cap-bands", "sh: a cone light scales each band by the cap's mean of its Legendre polynomial",
     "illumination/spherical_harmonics.cpp",
     "return {1, (1 + c) / 2, c * (1 + c) / 2,", "return {1, (1 + c) / 2, (1 + c) / 2,",
     "svi_render_tests", "Sh.AreaLightsMatchTheReference"),
    ("sh-sphere-cap", "sh: a sphere light is the mean over the cone it subtends", "techniques/sh.glsl",
     "float c = dist > r ? sqrt(1.0 - (r / dist) * (r / dist)) : -1.0;", "float c = 1.0;",
     "svi_render_tests", "Sh.AreaLightsMatchTheReference"),
    ("path-cone", "path: an area light's direction is drawn uniformly from its cone", "path_trace.comp",
     "float cosTheta = 1.0 - rand(rng) * (1.0 - c)", "float cosTheta = 1.0 - rand(rng) * rand(rng) * (1.0 - c)",
     "svi_render_tests", "Path.AreaLightsConvergeToTheShadowRayIntegral"),
    ("cache-store-digest", "a cache file's store digest is of the store's voxels", "illumination/cache_file.cpp",
     "add(store.stats(k)->checksum);", "(void)k;",
     "svi_render_tests", "CacheFile.StoreDigestIsOfTheVoxels"),
    ("frame-buffers-kept", "a repeated frame allocates no frame buffers", "render/renderer.cpp",
     "if (frame_ && frame_->tilePixels == tilePixels && frame_->lightCount >= lights) return *frame_;", "",
     "svi_render_tests", "RenderGpu.FrameBuffersAreKeptBetweenFramesAndHoldNothingOver"),
    ("frame-buffers-lights", "kept frame buffers grow with the frame's lights", "render/renderer.cpp",
     "frame_->lightCount >= lights) return *frame_;", "true) return *frame_;",
     "svi_render_tests", "RenderGpu.FrameBuffersAreKeptBetweenFramesAndHoldNothingOver"),
    ("frame-buffers-released", "setVolume gives the kept frame buffers' bytes back", "render/renderer.cpp",
     "    caches_.clear();\n    frame_.reset();", "    caches_.clear();",
     "svi_render_tests", "RenderGpu.FrameBuffersAreKeptBetweenFramesAndHoldNothingOver"),
    ("terminate-bound", "a ray stopped below transmittance T leaves out at most T", "raycast.glsl",
     "if (T < frame.march.y) break;", "if (T < 2.0 * frame.march.y) break;",
     "svi_render_tests", "RenderGpu.EarlyTerminationLeavesOutAtMostItsTransmittance"),
    ("terminate-option", "--terminate-below reaches the frame", "tools/svi/cmd_render.cpp",
     'fs.terminateBelow = sparse::parseNumber(a.terminateBelow, "--terminate-below");',
     'sparse::parseNumber(a.terminateBelow, "--terminate-below");',
     "svi_cli_tests", "RenderOptions.TerminateBelowStopsRaysEarlier"),
    ("blend-other-levels", "a resident pool mapping slots of another level takes the blend pipeline (phong's stencil)", "render/renderer.cpp",
     "pool_->pool().mapsOtherLevels(pool_->level());", "false;",
     "svi_streaming_tests", "Lod.ACutOfAnotherLevelEverywhereShadesAsTheModelSays"),
    ("loop-limit-pause", "a ray past lavapipe's loop limit pauses and goes on in another pass", "raycast.glsl",
     "loops += 3u + loopCharge;", "loops += 0u;",
     "svi_stability_tests", "Stability.ExtremeStepsAndTheLoopLimit"),
    ("loop-limit-resume", "a paused ray goes on from the state it left", "raycast.glsl",
     "if (frame.tile.z > 0u) {  // a paused ray", "if (false) {  // a paused ray",
     "svi_stability_tests", "Stability.ExtremeStepsAndTheLoopLimit"),
    ("lao-loop-limit", "lao refuses an update pass past the driver's loop limit", "illumination/slot_cache.cpp",
     "    if (loops > limit)\n", "    if (false)\n",
     "svi_render_tests", "Lao.PassesPastTheDriversLoopLimitAreRefused"),
    ("sh-loop-limit", "sh refuses an update pass past the driver's loop limit", "illumination/sh.cpp",
     'refusePastLoopLimit(v, 1, directions, uint64_t(std::ceil(R / dt - 1e-9)), true, "--sh-directions",',
     'refusePastLoopLimit(v, 1, directions, 0, true, "--sh-directions",',
     "svi_render_tests", "Sh.PassesPastTheDriversLoopLimitAreRefused"),
]


# Modules compiled from another module's source with glslang -D options (shaders/CMakeLists.txt).
VARIANTS = {"ao_update_far": ("ao_update", ["-DSVI_AO_FAR"]),
            "ao_update_dense": ("ao_update", ["-DSVI_DENSE_SOURCE"]),
            "ao_update_far_dense": ("ao_update", ["-DSVI_AO_FAR", "-DSVI_DENSE_SOURCE"])}


def compile_all(src, spirv_dir, out):
    # The ray-caster wrappers are generated by the build; the rest are shaders/<name>.comp.
    for name in sorted(os.listdir(spirv_dir)):
        if not name.endswith(".spv"):
            continue
        module = name[:-4]
        base, defines = VARIANTS.get(module, (module, []))
        wrapper = os.path.join(spirv_dir, base + ".comp")
        source = wrapper if os.path.exists(wrapper) else os.path.join(src, base + ".comp")
        r = subprocess.run(["glslangValidator", "-s", "-V", "--target-env", "vulkan1.1"] + defines + ["-I" + src, source,
                            "-o", os.path.join(out, name)], capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(module + ": " + r.stdout + r.stderr)


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else "build"
    only = set(sys.argv[2:])
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    spirv = os.path.join(build, "shaders", "spirv")
    survived = 0
    print("| mutation | claim | test | result |\n|---|---|---|---|")
    for name, claim, path, text, repl, binary, test in MUTATIONS:
        if only and name not in only:
            continue
        host = not os.path.exists(os.path.join(root, "shaders", path))
        with tempfile.TemporaryDirectory() as tmp:
            src, out = os.path.join(tmp, "shaders"), os.path.join(tmp, "spirv")
            f = os.path.join(root, path) if host else os.path.join(src, path)
            if not host:
                shutil.copytree(os.path.join(root, "shaders"), src)
                os.mkdir(out)
            body = open(os.path.join(root, path) if host else f).read()
            if body.count(text) != 1:
                print(f"| {name} | {claim} | {test} | NOT APPLIED: text found {body.count(text)} times |")
                survived += 1
                continue
            env = dict(os.environ, SVI_VALIDATION="1")
            try:
                open(f, "w").write(body.replace(text, repl))
                if host:
                    subprocess.run(["ninja", "-C", build, binary], check=True, capture_output=True)
                else:
                    compile_all(src, spirv, out)
                    env["SVI_SHADER_DIR"] = out
                r = subprocess.run([os.path.join(build, "tests", binary), "--gtest_filter=" + test],
                                   capture_output=True, text=True, env=env)
            finally:
                if host:
                    open(f, "w").write(body)
                    subprocess.run(["ninja", "-C", build, binary], check=True, capture_output=True)
            failure = next((l.strip() for l in r.stdout.splitlines() if "Failure" in l or "Expected" in l
                            or "actual" in l), "")
            for l in r.stdout.splitlines():
                if "actual:" in l or "Which is" in l or "differ" in l:
                    failure = l.strip()
                    break
            if r.returncode == 0:
                survived += 1
            verdict = "fails: " + failure[:140].replace("|", "/") if r.returncode != 0 else "SURVIVED (test passed)"
            print(f"| {name}: `{path}`: `{text.splitlines()[0][:60]}` → `{repl[:50]}` | {claim} | `{test}` | {verdict} |",
                  flush=True)
    sys.exit(1 if survived else 0)


if __name__ == "__main__":
    main()
