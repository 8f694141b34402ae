/* A transparent background through the C ABI (`th_render_options.transparent`): the frames'
 * alpha is 0 where nothing is drawn and 255 on the head, fractional only at anti-aliased
 * edges; an opaque background gives 255 everywhere; a dump keeps the alpha in raw RGBA and
 * refuses an output without alpha.
 * Usage: alpha_test OUT_DIR
 * Exits 0, printing "all checks passed", when every check does. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"

#define W 64
#define H 48

/* How many of the frame's pixels have alpha 0, 255, and anything between. */
struct alphas {
  long clear, opaque, between;
};

static struct alphas count_alpha(const unsigned char *rgba, size_t n) {
  struct alphas a = {0, 0, 0};
  size_t i;
  for (i = 0; i < n; i++) {
    unsigned char v = rgba[4 * i + 3];
    if (v == 0) a.clear++;
    else if (v == 255) a.opaque++;
    else a.between++;
  }
  return a;
}

/* The alpha at (x, y) of a W × H frame. */
static unsigned char alpha_at(const unsigned char *rgba, int x, int y) {
  return rgba[4 * ((size_t)y * W + (size_t)x) + 3];
}

/* Renders the head at t = 0.1 with `o` into `rgba` (W × H, packed rows). */
static void render(th_head *h, th_render_options *o, unsigned char *rgba) {
  o->width = W;
  o->height = H;
  OK(th_head_attach_renderer(h, o));
  OK(th_head_render(h, 0.1, rgba, 4 * W * H, 4 * W));
}

/* The corners show the background, the middle of the frame the face. */
static void check_head_on_nothing(const unsigned char *rgba) {
  CHECK(alpha_at(rgba, 0, 0) == 0 && alpha_at(rgba, W - 1, 0) == 0);
  CHECK(alpha_at(rgba, 0, H - 1) == 0 && alpha_at(rgba, W - 1, H - 1) == 0);
  CHECK(alpha_at(rgba, W / 2, H / 2) == 255);
}

static void frames(th_head *h) {
  unsigned char *rgba = (unsigned char *)calloc(4 * W * H, 1);
  th_render_options o = TH_RENDER_OPTIONS_INIT;
  struct alphas a;
  CHECK(o.transparent == 0 && th_render_options_default().transparent == 0);

  /* Opaque (the default): alpha 255 everywhere. */
  render(h, &o, rgba);
  a = count_alpha(rgba, W * H);
  CHECK(a.opaque == W * H);

  /* One sample, no anti-aliasing: every pixel is drawn or not. */
  o.samples = 1;
  o.antialias = TH_ANTIALIAS_NONE;
  o.transparent = 1;
  render(h, &o, rgba);
  a = count_alpha(rgba, W * H);
  printf("1 sample: %ld clear, %ld opaque, %ld between\n", a.clear, a.opaque, a.between);
  CHECK(a.between == 0);
  CHECK(a.clear > W * H / 4 && a.opaque > W * H / 20);
  check_head_on_nothing(rgba);

  /* Four samples: the silhouette's pixels are partly covered. */
  o.samples = 4;
  render(h, &o, rgba);
  a = count_alpha(rgba, W * H);
  printf("4 samples: %ld clear, %ld opaque, %ld between\n", a.clear, a.opaque, a.between);
  CHECK(a.between > 0 && a.between < a.opaque);
  CHECK(a.clear > W * H / 4);
  check_head_on_nothing(rgba);

  o.transparent = 2;
  EXPECT(th_head_attach_renderer(h, &o), TH_STATUS_INVALID_ARGUMENT);
  OK(th_head_detach_renderer(h));
  free(rgba);
}

static void dump(th_head *h, const char *dir) {
  th_dump_options d = TH_DUMP_OPTIONS_INIT;
  char path[1024];
  uint64_t n = 0;
  size_t frame = 4 * W * H;
  unsigned char *rgba = (unsigned char *)malloc(frame);
  FILE *f;
  d.render.width = W;
  d.render.height = H;
  d.render.samples = 1;
  d.render.transparent = 1;
  d.fps = 25.0;
  snprintf(path, sizeof path, "%s/alpha.y4m", dir);
  d.output = path;
  d.output_len = strlen(path);
  EXPECT(th_head_dump(h, &d, &n), TH_STATUS_INVALID_ARGUMENT); /* Y4M has no alpha */
  snprintf(path, sizeof path, "%s/alpha.rgba", dir);
  d.output_len = strlen(path);
  OK(th_head_dump(h, &d, &n));
  CHECK(n == 10); /* 0.4 s at 25 fps */
  f = fopen(path, "rb");
  CHECK(f != NULL);
  if (f != NULL) {
    /* The third frame is the one at t = 0.08 s. */
    CHECK(fseek(f, (long)(2 * frame), SEEK_SET) == 0);
    CHECK(fread(rgba, 1, frame, f) == frame);
    check_head_on_nothing(rgba);
    CHECK(fseek(f, 0, SEEK_END) == 0);
    CHECK(ftell(f) == (long)(10 * frame));
    fclose(f);
  }
  free(rgba);
}

int main(int argc, char **argv) {
  th_head *h = NULL;
  if (argc < 2) {
    fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  OK(th_head_new(TH_ABI_VERSION, NULL, &h));
  OK(th_head_push_phoneme(h, S("a"), 0.0, 0.4));
  OK(th_head_finish(h, 0.4));
  frames(h);
  dump(h, argv[1]);
  th_head_free(h);
  if (failures != 0) {
    fprintf(stderr, "%d checks failed\n", failures);
    return 1;
  }
  printf("all checks passed\n");
  return 0;
}
