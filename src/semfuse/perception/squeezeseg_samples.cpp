#include "semfuse/perception/squeezeseg_samples.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <regex>

#include "semfuse/core/error.hpp"

namespace semfuse::perception {

SqueezeSegSample read_squeezeseg_sample(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  ensure<InputError>(in.good(), "SqueezeSeg sample '{}' cannot be read", path.string());
  char magic[8] = {};
  in.read(magic, 8);
  ensure<InputError>(in.good() && std::memcmp(magic, "\x93NUMPY", 6) == 0,
                     "'{}' is not a NumPy .npy file", path.string());
  std::size_t header_len = 0;
  if (magic[6] == 1) {
    unsigned char b[2];
    in.read(reinterpret_cast<char*>(b), 2);
    header_len = b[0] | (static_cast<std::size_t>(b[1]) << 8);
  } else {
    unsigned char b[4];
    in.read(reinterpret_cast<char*>(b), 4);
    header_len = b[0] | (static_cast<std::size_t>(b[1]) << 8) |
                 (static_cast<std::size_t>(b[2]) << 16) | (static_cast<std::size_t>(b[3]) << 24);
  }
  std::string header(header_len, '\0');
  in.read(header.data(), static_cast<std::streamsize>(header_len));
  ensure<InputError>(in.good(), "'{}': truncated .npy header", path.string());
  std::smatch m;
  ensure<InputError>(
      header.find("'descr': '<f4'") != std::string::npos &&
          header.find("'fortran_order': False") != std::string::npos &&
          std::regex_search(header, m, std::regex(R"('shape': \((\d+), (\d+), (\d+)\))")) &&
          m[3] == "6",
      "'{}': expected float32 (H, W, 6) in C order, header says {}", path.string(), header);
  SqueezeSegSample s;
  s.name = path.stem().string();
  s.height = std::stoi(m[1]);
  s.width = std::stoi(m[2]);
  const std::size_t n = static_cast<std::size_t>(s.height) * static_cast<std::size_t>(s.width);
  std::vector<float> v(n * 6);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * 4));
  ensure<InputError>(in.gcount() == static_cast<std::streamsize>(v.size() * 4),
                     "'{}': data shorter than its shape", path.string());
  for (std::size_t p = 0; p < n; ++p) {
    const float* f = &v[p * 6];
    if (!(f[4] > 0.f)) continue;  // no return in this pixel
    s.points.push_back(f[0], f[1], f[2], f[3]);
    s.label.push_back(static_cast<int>(std::lround(f[5])));
    s.pixel.push_back(static_cast<int>(p));
  }
  return s;
}

SqueezeSegScore& SqueezeSegScore::operator+=(const SqueezeSegScore& o) {
  car += o.car;
  vehicle += o.vehicle;
  pedestrian += o.pedestrian;
  points += o.points;
  return *this;
}

SqueezeSegScore score_squeezeseg(const SqueezeSegSample& sample, const std::vector<Label>& labels,
                                 const Taxonomy& taxonomy) {
  ensure<InputError>(labels.size() == sample.label.size(),
                     "SqueezeSeg '{}': {} labels for {} points", sample.name, labels.size(),
                     sample.label.size());
  const Label car = taxonomy.index_of("car"), truck = taxonomy.index_of("truck"),
              person = taxonomy.index_of("person");
  const auto add = [](IouCounts& c, bool gt, bool pred) {
    c.tp += gt && pred ? 1 : 0;
    c.fp += !gt && pred ? 1 : 0;
    c.fn += gt && !pred ? 1 : 0;
  };
  SqueezeSegScore s;
  s.points = labels.size();
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const int gt = sample.label[i];
    add(s.car, gt == 1, labels[i] == car);
    add(s.vehicle, gt == 1, labels[i] == car || labels[i] == truck);
    if (gt != 3) add(s.pedestrian, gt == 2, labels[i] == person);
  }
  return s;
}

}  // namespace semfuse::perception
