/* Bad input through Sinew's C ABI: every case returns its status and a message, and writes
 * nothing to the caller's outputs. Exits non-zero on the first failed expectation.
 *
 *   ./bad_input path/to/Fox.glb
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sinew.h"

static int failures = 0;
static int cases = 0;

/* The call returned `want`, and the thread's last error is a non-empty message containing
 * `needle` (NULL: any). */
static void expect(const char *what, SinewStatus got, SinewStatus want, const char *needle) {
    char msg[1024];
    size_t n = 0;
    SinewStatus ls = sinew_last_error(msg, sizeof msg, &n);
    cases++;
    if (got != want) {
        fprintf(stderr, "FAIL %s: got %s, want %s (%s)\n", what, sinew_status_str(got),
                sinew_status_str(want), msg);
        failures++;
        return;
    }
    if (want == SINEW_OK) return;
    if (ls != SINEW_OK || n == 0 || strlen(msg) != n) {
        fprintf(stderr, "FAIL %s: no message (%s)\n", what, sinew_status_str(ls));
        failures++;
        return;
    }
    if (needle && !strstr(msg, needle)) {
        fprintf(stderr, "FAIL %s: message \"%s\" lacks \"%s\"\n", what, msg, needle);
        failures++;
        return;
    }
    printf("ok   %-44s %-26s %s\n", what, sinew_status_str(got), msg);
}

static void expect_true(const char *what, int cond) {
    cases++;
    if (!cond) {
        fprintf(stderr, "FAIL %s\n", what);
        failures++;
    }
}

/* Whether `n` bytes at `p` all equal `b`. */
static int untouched(const void *p, size_t n, unsigned char b) {
    const unsigned char *c = p;
    for (size_t i = 0; i < n; i++)
        if (c[i] != b) return 0;
    return 1;
}

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : "Fox.glb";
    SinewModel *fox = NULL;
    if (sinew_model_load(path, &fox) != SINEW_OK) {
        fprintf(stderr, "cannot load %s\n", path);
        return 1;
    }
    uint32_t walk = 0;
    expect("clip index of Walk", sinew_model_clip_index(fox, "Walk", &walk), SINEW_OK, NULL);

    /* --- last error and status strings ------------------------------------------------ */
    {
        size_t need = 0;
        sinew_model_clip_index(fox, "Jump", &walk);
        SinewStatus s = sinew_last_error(NULL, 0, &need);
        expect_true("last_error size query is BUFFER_TOO_SMALL", s == SINEW_E_BUFFER_TOO_SMALL);
        char tiny[4] = {'x', 'x', 'x', 'x'};
        size_t need2 = 0;
        s = sinew_last_error(tiny, sizeof tiny, &need2);
        expect_true("last_error into 4 bytes writes nothing",
                    s == SINEW_E_BUFFER_TOO_SMALL && need2 == need && untouched(tiny, 4, 'x'));
        expect_true("last_error with NULL written", sinew_last_error(tiny, 4, NULL) == SINEW_E_NULL);
        expect_true("status_str of an unknown value",
                    strcmp(sinew_status_str(999), "SINEW_E_UNKNOWN") == 0);
        expect_true("abi version", sinew_abi_version() == SINEW_ABI_VERSION);
    }

    /* --- model loading ------------------------------------------------------------------ */
    {
        SinewModel *m = (SinewModel *)(uintptr_t)0x1234;
        expect("load: NULL path", sinew_model_load(NULL, &m), SINEW_E_NULL, "path");
        expect("load: NULL out", sinew_model_load(path, NULL), SINEW_E_NULL, "out");
        expect("load: missing file", sinew_model_load("/nonexistent/Fox.glb", &m), SINEW_E_IO,
               "Fox.glb");
        static const unsigned char corrupt[] = "glTF\x02\x00\x00\x00\xff\xff\xff\x7f garbage";
        expect("load_bytes: corrupt GLB",
               sinew_model_load_bytes(corrupt, sizeof corrupt - 1, NULL, "corrupt.glb", &m),
               SINEW_E_MODEL, "corrupt.glb");
        static const char json[] = "{\"asset\":{\"version\":\"2.0\"},\"nodes\":[{\"mesh\":7}]}";
        expect("load_bytes: glTF with a bad mesh index",
               sinew_model_load_bytes((const unsigned char *)json, sizeof json - 1, NULL,
                                      "bad.gltf", &m),
               SINEW_E_MODEL, "bad.gltf");
        expect("load_bytes: NULL bytes", sinew_model_load_bytes(NULL, 10, NULL, NULL, &m),
               SINEW_E_NULL, "bytes");
        const char bad_utf8[] = {'\xff', '\xfe', 0};
        expect("load: non-UTF-8 path", sinew_model_load(bad_utf8, &m), SINEW_E_UTF8, "UTF-8");
        expect_true("load failures wrote nothing", m == (SinewModel *)(uintptr_t)0x1234);
    }

    /* --- model queries ------------------------------------------------------------------ */
    {
        uint32_t n = 77;
        expect("clip_count: NULL model", sinew_model_clip_count(NULL, &n), SINEW_E_NULL, "model");
        expect("clip_count: NULL out", sinew_model_clip_count(fox, NULL), SINEW_E_NULL, "out");
        expect("clip_index: unknown clip", sinew_model_clip_index(fox, "Jump", &n),
               SINEW_E_NOT_FOUND, "Jump");
        expect_true("clip_index failure wrote nothing", n == 77);
        SinewMeshInfo info;
        memset(&info, 0xab, sizeof info);
        info.struct_size = sizeof info - 4;
        expect("mesh_info: struct_size too small", sinew_model_mesh_info(fox, 0, &info),
               SINEW_E_STRUCT_SIZE, "struct_size");
        expect_true("mesh_info failure wrote nothing",
                    untouched((char *)&info + 4, sizeof info - 4, 0xab));
        info.struct_size = sizeof info;
        expect("mesh_info: mesh past the meshes", sinew_model_mesh_info(fox, 99, &info),
               SINEW_E_INVALID_ARGUMENT, "mesh 99");
        char name[2] = {'z', 'z'};
        size_t need = 0;
        expect("clip_name: buffer too small", sinew_model_clip_name(fox, walk, name, 2, &need),
               SINEW_E_BUFFER_TOO_SMALL, "needed");
        expect_true("clip_name: needed = 5 (Walk + NUL), nothing written",
                    need == 5 && name[0] == 'z' && name[1] == 'z');
        SinewMeshInfo mi;
        memset(&mi, 0, sizeof mi);
        mi.struct_size = sizeof mi;
        sinew_model_mesh_info(fox, 0, &mi);
        uint32_t idx[4] = {9, 9, 9, 9};
        size_t nidx = 99;
        if (mi.index_count > 0) {
            expect("mesh_indices: buffer too small",
                   sinew_model_mesh_indices(fox, 0, idx, mi.index_count - 1, &nidx),
                   SINEW_E_BUFFER_TOO_SMALL, "index buffer");
        } else {
            /* The Fox is not indexed: the size query succeeds with 0 and writes no index. */
            expect("mesh_indices: non-indexed mesh", sinew_model_mesh_indices(fox, 0, idx, 0, &nidx),
                   SINEW_OK, NULL);
        }
        expect_true("mesh_indices: needed = index count, buffer untouched",
                    nidx == mi.index_count && idx[0] == 9 && idx[1] == 9 && idx[2] == 9 &&
                        idx[3] == 9);
        expect("mesh_indices: NULL needed", sinew_model_mesh_indices(fox, 0, idx, 4, NULL),
               SINEW_E_NULL, "needed");
    }

    /* --- instance creation -------------------------------------------------------------- */
    SinewInstanceDesc desc;
    memset(&desc, 0, sizeof desc);
    desc.struct_size = sizeof desc;
    desc.clip = (int32_t)walk;
    desc.speed = 1.0f;
    desc.skin_method = SINEW_SKIN_LBS;
    {
        SinewInstance *i = (SinewInstance *)(uintptr_t)0x99;
        SinewInstanceDesc d = desc;
        expect("create: NULL model", sinew_instance_create(NULL, &d, &i), SINEW_E_NULL, "model");
        expect("create: NULL desc", sinew_instance_create(fox, NULL, &i), SINEW_E_NULL, "desc");
        expect("create: NULL out", sinew_instance_create(fox, &d, NULL), SINEW_E_NULL, "out");
        d.struct_size = 8;
        expect("create: struct_size too small", sinew_instance_create(fox, &d, &i),
               SINEW_E_STRUCT_SIZE, "SinewInstanceDesc");
        d = desc;
        d.clip = 42;
        expect("create: unknown clip", sinew_instance_create(fox, &d, &i), SINEW_E_NOT_FOUND,
               "clip 42");
        d = desc;
        d.speed = NAN;
        expect("create: NaN speed", sinew_instance_create(fox, &d, &i), SINEW_E_INVALID_ARGUMENT,
               "speed");
        d = desc;
        d.skin_method = 77;
        expect("create: unknown skin method", sinew_instance_create(fox, &d, &i),
               SINEW_E_INVALID_ARGUMENT, "skin method 77");
        d = desc;
        d.flags = 0x100;
        expect("create: unknown flags", sinew_instance_create(fox, &d, &i),
               SINEW_E_INVALID_ARGUMENT, "flags");
        expect_true("create failures wrote nothing", i == (SinewInstance *)(uintptr_t)0x99);
    }

    SinewInstance *inst = NULL;
    expect("create", sinew_instance_create(fox, &desc, &inst), SINEW_OK, NULL);

    /* --- playback ------------------------------------------------------------------------ */
    {
        SinewAdvanceResult r;
        memset(&r, 0xcd, sizeof r);
        r.struct_size = sizeof r;
        expect("advance: NULL instance", sinew_instance_advance(NULL, 0.1, &r), SINEW_E_NULL,
               "instance");
        expect("advance: NaN dt", sinew_instance_advance(inst, NAN, &r), SINEW_E_INVALID_ARGUMENT,
               "dt is NaN");
        expect("advance: negative dt", sinew_instance_advance(inst, -0.5, &r),
               SINEW_E_INVALID_ARGUMENT, "dt is -0.5");
        expect("advance: infinite dt", sinew_instance_advance(inst, INFINITY, &r),
               SINEW_E_INVALID_ARGUMENT, "dt is inf");
        expect_true("advance failures wrote nothing",
                    untouched((char *)&r + 4, sizeof r - 4, 0xcd));
        int32_t clip = -5;
        float t = -1.0f;
        sinew_instance_clip_time(inst, &clip, &t);
        expect_true("clock did not move", clip == (int32_t)walk && t == 0.0f);
        r.struct_size = 4;
        expect("advance: result struct_size too small", sinew_instance_advance(inst, 0.1, &r),
               SINEW_E_STRUCT_SIZE, "SinewAdvanceResult");
        expect("play: unknown clip", sinew_instance_play(inst, 42), SINEW_E_NOT_FOUND, "clip 42");
        expect("cross_fade: unknown clip", sinew_instance_cross_fade(inst, 42, 0.2f),
               SINEW_E_NOT_FOUND, "clip 42");
        expect("cross_fade: negative duration", sinew_instance_cross_fade(inst, walk, -1.0f),
               SINEW_E_INVALID_ARGUMENT, "duration");
        expect("set_speed: NaN", sinew_instance_set_speed(inst, NAN), SINEW_E_INVALID_ARGUMENT,
               "speed");
        expect("seek: infinite", sinew_instance_seek(inst, INFINITY), SINEW_E_INVALID_ARGUMENT,
               "time");
        expect("set_loop_mode: unknown", sinew_instance_set_loop_mode(inst, 9),
               SINEW_E_INVALID_ARGUMENT, "loop mode 9");
        expect("set_root_motion: joint past skeleton", sinew_instance_set_root_motion(inst, 1000),
               SINEW_E_INVALID_ARGUMENT, "joint 1000");
        expect("set_skin_method: unknown", sinew_instance_set_skin_method(inst, 3),
               SINEW_E_INVALID_ARGUMENT, "skin method 3");
        expect("step: NaN dt", sinew_instance_step(inst, NAN), SINEW_E_INVALID_ARGUMENT, "dt");
        sinew_instance_clip_time(inst, &clip, &t);
        expect_true("failed calls did not change the player", clip == (int32_t)walk && t == 0.0f);
    }

    /* --- reading results ------------------------------------------------------------------ */
    {
        SinewMeshInfo info;
        memset(&info, 0, sizeof info);
        info.struct_size = sizeof info;
        sinew_model_mesh_info(fox, 0, &info);
        float small[30];
        memset(small, 0x5a, sizeof small);
        SinewVertexBuffer vb;
        memset(&vb, 0, sizeof vb);
        vb.struct_size = sizeof vb;
        vb.vertex_capacity = 10;
        vb.positions = small;
        uint32_t need = 0;
        expect("read_mesh: before any deform", sinew_instance_read_mesh(inst, 0, &vb, &need),
               SINEW_E_STATE, "not been deformed");
        expect("step", sinew_instance_step(inst, 1.0 / 60.0), SINEW_OK, NULL);
        expect("read_mesh: NULL instance", sinew_instance_read_mesh(NULL, 0, &vb, &need),
               SINEW_E_NULL, "instance");
        expect("read_mesh: NULL buffer", sinew_instance_read_mesh(inst, 0, NULL, &need),
               SINEW_E_NULL, "buffer");
        expect("read_mesh: NULL needed", sinew_instance_read_mesh(inst, 0, &vb, NULL),
               SINEW_E_NULL, "needed");
        expect("read_mesh: buffer too small", sinew_instance_read_mesh(inst, 0, &vb, &need),
               SINEW_E_BUFFER_TOO_SMALL, "vertex buffer");
        expect_true("read_mesh: needed = vertex count, nothing written",
                    need == info.vertex_count && untouched(small, sizeof small, 0x5a));
        vb.struct_size = sizeof vb - 8;
        expect("read_mesh: struct_size too small", sinew_instance_read_mesh(inst, 0, &vb, &need),
               SINEW_E_STRUCT_SIZE, "SinewVertexBuffer");
        float *big = malloc((size_t)info.vertex_count * 16 * sizeof(float));
        memset(big, 0x5a, (size_t)info.vertex_count * 16 * sizeof(float));
        vb.struct_size = sizeof vb;
        vb.vertex_capacity = info.vertex_count;
        vb.positions = big;
        vb.position_stride = 8;
        expect("read_mesh: stride below one element",
               sinew_instance_read_mesh(inst, 0, &vb, &need), SINEW_E_INVALID_ARGUMENT, "stride");
        vb.position_stride = 0;
        vb.tangents = big;
        if (!info.has_tangents)
            expect("read_mesh: tangents the mesh lacks",
                   sinew_instance_read_mesh(inst, 0, &vb, &need), SINEW_E_INVALID_ARGUMENT,
                   "tangents");
        expect("read_mesh: mesh past the meshes", sinew_instance_read_mesh(inst, 9, &vb, &need),
               SINEW_E_INVALID_ARGUMENT, "mesh 9");
        expect_true("read_mesh failures wrote nothing",
                    untouched(big, (size_t)info.vertex_count * 16 * sizeof(float), 0x5a));
        vb.tangents = NULL;
        expect("read_mesh: valid", sinew_instance_read_mesh(inst, 0, &vb, &need), SINEW_OK, NULL);
        expect_true("read_mesh wrote the positions", !untouched(big, 12, 0x5a));
        free(big);

        float pal[12];
        memset(pal, 0x33, sizeof pal);
        uint32_t joints = 0;
        expect("palette_matrices: buffer too small",
               sinew_instance_palette_matrices(inst, 0, pal, 1, &joints), SINEW_E_BUFFER_TOO_SMALL,
               "palette buffer");
        expect_true("palette: needed = skin joints, nothing written",
                    joints > 1 && untouched(pal, sizeof pal, 0x33));
        expect("palette_matrices: skin past the skins",
               sinew_instance_palette_matrices(inst, 5, pal, 1, &joints), SINEW_E_INVALID_ARGUMENT,
               "skin 5");
        float *dq = malloc((size_t)joints * 8 * sizeof(float));
        expect("palette_dual_quats: LBS evaluation",
               sinew_instance_palette_dual_quats(inst, 0, dq, joints, &joints), SINEW_E_STATE,
               "matrices only");
        sinew_instance_set_full_palettes(inst, 1);
        sinew_instance_evaluate(inst);
        expect("palette_dual_quats: full palettes",
               sinew_instance_palette_dual_quats(inst, 0, dq, joints, &joints), SINEW_OK, NULL);
        float n2 = dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2] + dq[3] * dq[3];
        expect_true("dual quaternion real part is unit", fabsf(n2 - 1.0f) < 1e-4f);
        free(dq);
        SinewEvent ev[1];
        expect("events: NULL needed", sinew_instance_events(inst, ev, 1, NULL), SINEW_E_NULL,
               "needed");
    }

    /* --- world ------------------------------------------------------------------------ */
    {
        SinewWorldDesc wd;
        memset(&wd, 0, sizeof wd);
        wd.struct_size = sizeof wd;
        wd.threads = 1;
        wd.hz = -60.0;
        SinewWorld *w = NULL;
        expect("world_create: negative rate", sinew_world_create(&wd, &w), SINEW_E_INVALID_ARGUMENT,
               "rate");
        wd.hz = 60.0;
        wd.struct_size = 4;
        expect("world_create: struct_size too small", sinew_world_create(&wd, &w),
               SINEW_E_STRUCT_SIZE, "SinewWorldDesc");
        expect_true("world_create failures wrote nothing", w == NULL);
        wd.struct_size = sizeof wd;
        expect("world_create", sinew_world_create(&wd, &w), SINEW_OK, NULL);
        uint64_t ch = 0;
        SinewInstanceDesc d = desc;
        d.clip = 42;
        expect("world_spawn: unknown clip", sinew_world_spawn(w, fox, &d, &ch), SINEW_E_NOT_FOUND,
               "clip 42");
        expect("world_step: NaN dt", sinew_world_step(w, NAN, NULL), SINEW_E_INVALID_ARGUMENT, "dt");
        expect("world_despawn: unknown character", sinew_world_despawn(w, 12345),
               SINEW_E_INVALID_ARGUMENT, "no character");
        sinew_world_destroy(w);
    }

    /* --- warp --------------------------------------------------------------------------- */
    {
        float handles[4] = {1, 1, 1, 1};
        SinewWarpDesc wd;
        memset(&wd, 0, sizeof wd);
        wd.struct_size = sizeof wd;
        wd.width = 16;
        wd.height = 16;
        wd.cells = 4;
        wd.method = SINEW_MLS_RIGID;
        wd.alpha = 1.0f;
        wd.rest_handles = handles;
        wd.handle_count = 2;
        SinewWarp *wp = NULL;
        expect("warp_create: coincident handles", sinew_warp_create(&wd, &wp),
               SINEW_E_INVALID_ARGUMENT, "coincide");
        wd.rest_handles = NULL;
        expect("warp_create: NULL handles", sinew_warp_create(&wd, &wp), SINEW_E_NULL,
               "rest_handles");
        expect_true("warp_create failures wrote nothing", wp == NULL);
    }

    sinew_instance_destroy(inst);
    sinew_model_release(fox);
    /* Releasing NULL and destroying NULL are no-ops. */
    sinew_model_release(NULL);
    sinew_instance_destroy(NULL);
    printf("%d cases, %d failures\n", cases, failures);
    return failures ? 1 : 0;
}
