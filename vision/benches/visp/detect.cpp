// ViSP's side of the detector comparison in BENCHMARKS.md ("Camera"):
// ViSP 3.5's vpDetectorAprilTag (TAG_36h11, one thread, the same quad
// decimation) on the very frames servod-vision's bench rendered
// (`cargo run --release -p vision --example bench_detect -- DIR`), read as
// PGM. Prints one Markdown row per frame set: median ms per detect() over
// REPS calls of every frame, frames detected, corner RMS against the
// renderer's truth (truth.csv, pixel centres at integers: ViSP's polygon is
// AprilTag's, centres at +0.5, so 0.5 is subtracted; the corner order is
// matched over the four rotations, so only the positions count).
//
// Build and run: vision/benches/visp/run.sh DIR [REPS] [DECIMATE]

#include <visp3/core/vpImage.h>
#include <visp3/detection/vpDetectorAprilTag.h>
#include <visp3/io/vpImageIo.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

int main(int argc, char **argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s DIR [REPS] [DECIMATE]\n", argv[0]);
    return 2;
  }
  std::string dir = argv[1];
  int reps = argc > 2 ? std::atoi(argv[2]) : 20;
  float decimate = argc > 3 ? static_cast<float>(std::atof(argv[3])) : 2.0f;
  std::ifstream csv(dir + "/truth.csv");
  std::string line;
  std::getline(csv, line);
  // set name ("640x480_s0") -> (file, truth corners)
  std::map<std::string, std::vector<std::pair<std::string, std::vector<double>>>> sets;
  std::vector<std::string> order;
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string file, cell;
    std::getline(ss, file, ',');
    std::vector<double> t;
    while (std::getline(ss, cell, ','))
      t.push_back(std::stod(cell));
    std::string set = file.substr(0, file.rfind('_'));
    if (!sets.count(set))
      order.push_back(set);
    sets[set].push_back({file, t});
  }
  std::printf("| detector | frames | noise σ | ms/frame (median) | detected | corner RMS px |\n|---|---|---|---|---|---|\n");
  for (const auto &name : order) {
    vpDetectorAprilTag det(vpDetectorAprilTag::TAG_36h11);
    det.setAprilTagQuadDecimate(decimate);
    det.setAprilTagNbThreads(1);
    std::vector<double> times, sq;
    int found = 0, n = 0;
    for (const auto &f : sets[name]) {
      vpImage<unsigned char> I;
      vpImageIo::read(I, dir + "/" + f.first);
      ++n;
      bool ok = false;
      for (int r = 0; r < reps; ++r) {
        auto t0 = std::chrono::steady_clock::now();
        ok = det.detect(I);
        times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      }
      if (!ok || det.getNbObjects() == 0)
        continue;
      ++found;
      std::vector<vpImagePoint> p = det.getPolygon(0);
      double best = 1e300;
      for (int rot = 0; rot < 4; ++rot) {
        double s = 0;
        for (int k = 0; k < 4; ++k) {
          const vpImagePoint &q = p[(k + rot) % 4];
          double du = q.get_u() - 0.5 - f.second[2 * k], dv = q.get_v() - 0.5 - f.second[2 * k + 1];
          s += du * du + dv * dv;
        }
        best = std::min(best, s);
      }
      sq.push_back(best / 4);
    }
    std::sort(times.begin(), times.end());
    double mean_sq = 0;
    for (double v : sq)
      mean_sq += v;
    mean_sq /= std::max<size_t>(1, sq.size());
    std::string res = name.substr(0, name.find('_'));
    std::string sigma = name.substr(name.find("_s") + 2);
    std::printf("| ViSP 3.5 vpDetectorAprilTag (decimate %g) | %s | %s | %.2f | %d/%d | %.3f |\n", decimate,
                res.c_str(), sigma.c_str(), times[times.size() / 2], found, n, std::sqrt(mean_sq));
  }
  return 0;
}
