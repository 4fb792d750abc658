/* Loads the Fox, plays Walk, cross-fades to Run, skins with DQS and LBS through Sinew's C ABI
 * and prints a checksum of the deformed vertices (the Rust example `fox_checksum` and the C#
 * program print the same lines).
 *
 *   cc -I crates/sinew-capi/include examples/c/fox.c target/debug/libsinew_capi.a -lm -lpthread -ldl
 *   ./a.out "$SINEW_SHARED/gltf/Fox/Fox.glb"
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sinew.h"

#define CHECK(call)                                                                        \
    do {                                                                                   \
        SinewStatus s_ = (call);                                                           \
        if (s_ != SINEW_OK) {                                                              \
            char msg_[512];                                                                \
            size_t n_ = 0;                                                                 \
            sinew_last_error(msg_, sizeof msg_, &n_);                                      \
            fprintf(stderr, "%s:%d: %s -> %s: %s\n", __FILE__, __LINE__, #call,           \
                    sinew_status_str(s_), msg_);                                           \
            exit(1);                                                                       \
        }                                                                                  \
    } while (0)

/* FNV-1a 64 over the bytes of the floats, and a weighted sum. */
static void checksum(const float *p, size_t floats, uint64_t *h, double *sum) {
    const unsigned char *b = (const unsigned char *)p;
    for (size_t i = 0; i < floats * sizeof(float); i++) {
        *h ^= b[i];
        *h *= 0x100000001b3ULL;
    }
    for (size_t i = 0; i + 2 < floats; i += 3) *sum += p[i] + 2.0 * p[i + 1] + 3.0 * p[i + 2];
}

static void run(const SinewModel *fox, uint32_t method, const char *label, const char *dump) {
    uint32_t walk, run_clip, meshes;
    CHECK(sinew_model_clip_index(fox, "Walk", &walk));
    CHECK(sinew_model_clip_index(fox, "Run", &run_clip));
    CHECK(sinew_model_mesh_count(fox, &meshes));

    SinewInstanceDesc desc;
    memset(&desc, 0, sizeof desc);
    desc.struct_size = sizeof desc;
    desc.clip = (int32_t)walk;
    desc.speed = 1.0f;
    desc.skin_method = method;
    SinewInstance *inst = NULL;
    CHECK(sinew_instance_create(fox, &desc, &inst));

    uint32_t events = 0;
    for (int frame = 0; frame < 90; frame++) {
        if (frame == 40) CHECK(sinew_instance_cross_fade(inst, run_clip, 0.3f));
        SinewAdvanceResult r;
        memset(&r, 0, sizeof r);
        r.struct_size = sizeof r;
        CHECK(sinew_instance_advance(inst, 1.0 / 60.0, &r));
        events += r.event_count;
        CHECK(sinew_instance_evaluate(inst));
        CHECK(sinew_instance_deform(inst));
    }

    uint64_t h = 0xcbf29ce484222325ULL;
    double sum = 0.0;
    uint32_t total = 0;
    FILE *out = dump ? fopen(dump, "wb") : NULL;
    for (uint32_t m = 0; m < meshes; m++) {
        SinewMeshInfo info;
        memset(&info, 0, sizeof info);
        info.struct_size = sizeof info;
        CHECK(sinew_model_mesh_info(fox, m, &info));
        /* Interleaved position + normal, as a renderer's vertex buffer would be. */
        float *verts = calloc((size_t)info.vertex_count * 6, sizeof(float));
        float *pos = calloc((size_t)info.vertex_count * 3, sizeof(float));
        SinewVertexBuffer buf;
        memset(&buf, 0, sizeof buf);
        buf.struct_size = sizeof buf;
        buf.vertex_capacity = info.vertex_count;
        buf.positions = verts;
        buf.position_stride = 6 * sizeof(float);
        buf.normals = info.has_normals ? verts + 3 : NULL;
        buf.normal_stride = 6 * sizeof(float);
        uint32_t needed = 0;
        CHECK(sinew_instance_read_mesh(inst, m, &buf, &needed));
        for (uint32_t v = 0; v < info.vertex_count; v++) memcpy(pos + 3 * v, verts + 6 * v, 12);
        checksum(pos, (size_t)info.vertex_count * 3, &h, &sum);
        if (out) fwrite(pos, sizeof(float), (size_t)info.vertex_count * 3, out);
        total += info.vertex_count;
        free(verts);
        free(pos);
    }
    if (out) fclose(out);

    uint32_t skins, joints = 0, need = 0;
    CHECK(sinew_model_skin_count(fox, &skins));
    if (skins > 0) {
        CHECK(sinew_model_skin_joint_count(fox, 0, &joints));
        float *pal = malloc((size_t)joints * 12 * sizeof(float));
        CHECK(sinew_instance_palette_matrices(inst, 0, pal, joints, &need));
        free(pal);
    }
    printf("fox %s: vertices %" PRIu32 " events %" PRIu32 " fnv1a64 %016" PRIx64 " sum %.6f\n",
           label, total, events, h, sum);
    sinew_instance_destroy(inst);
}

int main(int argc, char **argv) {
    if (sinew_abi_version() != SINEW_ABI_VERSION) {
        fprintf(stderr, "library ABI %u, header ABI %u\n", sinew_abi_version(), SINEW_ABI_VERSION);
        return 1;
    }
    const char *path = argc > 1 ? argv[1] : "Fox.glb";
    SinewModel *fox = NULL;
    CHECK(sinew_model_load(path, &fox));
    run(fox, SINEW_SKIN_DQS, "dqs", argc > 2 ? argv[2] : NULL);
    run(fox, SINEW_SKIN_LBS, "lbs", argc > 3 ? argv[3] : NULL);
    sinew_model_release(fox);
    return 0;
}
