// hello.cpp: the C++ wrapper (talkinghead.hpp): a head, a few phonemes, and the articulatory
// measures at their centres.
//
// Build: c++ -std=c++11 hello.cpp $(pkg-config --cflags --libs talkinghead) -o hello
#include <cstdio>
#include <vector>

#include <talkinghead.hpp>

int main() {
  try {
    th::Head head;  // the built-in head and mapping
    const char *phones[] = {"h", "ɛ", "l", "oʊ"};
    for (int i = 0; i < 4; i++) head.push_phoneme(phones[i], 0.1 * i, 0.1);
    head.finish(0.4);
    std::vector<float> m = head.measures(0.15);  // the centre of [ɛ]
    for (size_t i = 0; i < m.size(); i++) std::printf("%s\t%.2f\n", th_measure_name(i), m[i]);
    head.push_phoneme("a", 1.0, 0.1);  // finished: throws
  } catch (const th::Error &e) {
    if (e.status() != TH_STATUS_INVALID_ARGUMENT) {
      std::fprintf(stderr, "hello: %s\n", e.what());
      return 1;
    }
    std::printf("expected error: %s\n", e.what());
    return 0;
  }
  return 1;
}
