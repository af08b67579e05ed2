// `semfuse eval`: evaluates outputs after a run. Two forms:
//  - `--kitti DATA --clouds OUT/clouds`: fused KITTI clouds against the label_2 boxes (fraction of
//    in-car-box points labelled car, false-car fraction away from every box);
//  - `--nuscenes ROOT --clouds OUT/clouds`: the same figures (and pedestrians) against nuScenes'
//    3D annotations, for a run on `semfuse import nuscenes` output;
//  - `--metrics A.json [B.json ...]`: a side-by-side mIoU / timing table of runs;
//  - `--squeezeseg DIR --model M`: a LiDAR network's per-point car / pedestrian IoU on SqueezeSeg's
//    labelled KITTI range images.

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <opencv2/core.hpp>
#include <regex>

#include "commands.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/core/yaml_util.hpp"
#include "semfuse/eval/kitti_boxes.hpp"
#include "semfuse/eval/nuscenes_boxes.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/json_writer.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/nuscenes.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/lidar_geometry.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/squeezeseg_samples.hpp"

namespace semfuse::app {
namespace fs = std::filesystem;

namespace {

struct EvalOptions {
  std::string kitti;
  std::string clouds;
  std::vector<std::string> metrics;
  std::string json_out;
  double margin_m = 0.25;
  std::string frame;       ///< with --clouds FILE.ply: the KITTI frame it shows
  std::string squeezeseg;  ///< SqueezeSeg .npy folder
  std::string model;       ///< LiDAR manifest for --squeezeseg
  std::string models_root;
  std::string nuscenes;  ///< nuScenes root (with --clouds from a run on its import)
  std::string scene;     ///< nuScenes scene ("" = the first, as the import)
  std::string mapping;   ///< nuScenes category mapping ("" = configs/mappings/nuscenes.yaml)
};

void eval_kitti(const EvalOptions& o) {
  const Taxonomy tax = io::default_taxonomy();
  const Label car = tax.index_of("car");
  eval::KittiBoxCounts total;
  io::Json j;
  std::size_t frames = 0;
  fmt::print("{:<10} {:>9} {:>9} {:>8} {:>9} {:>8}\n", "frame", "car boxes", "in-box pts", "car %",
             "away pts", "car %");
  // --clouds is a folder of <frame>.ply (semfuse run), or one .ply (segment-scan --ply) that
  // shows frame --frame (default: the file's name).
  const bool one_file = fs::is_regular_file(o.clouds);
  const std::string one_id = o.frame.empty() ? fs::path(o.clouds).stem().string() : o.frame;
  if (!one_file && !o.frame.empty()) throw UsageError("--frame goes with --clouds FILE.ply");
  for (const auto& f : io::list_kitti_object(o.kitti)) {
    if (!f.label) continue;
    if (one_file && f.id != one_id) continue;
    const fs::path ply = one_file ? fs::path(o.clouds) : fs::path(o.clouds) / (f.id + ".ply");
    if (!fs::exists(ply)) {
      fmt::print("{:<10} missing {}\n", f.id, ply.string());
      continue;
    }
    const io::LabelledPoints cloud = io::read_labelled_ply(ply);
    const cv::Mat img = io::read_image(f.image, 1);
    const auto c =
        eval::check_kitti_boxes(cloud.points, cloud.labels, car, io::read_kitti_labels(*f.label),
                                io::read_kitti_calib(f.calib), img.cols, img.rows, o.margin_m);
    fmt::print("{:<10} {:>9} {:>9} {:>8.1f} {:>9} {:>8.1f}\n", f.id, c.car_boxes, c.in_car_box,
               100 * c.in_box_car_fraction(), c.away, 100 * c.away_car_fraction());
    io::Json& fj = j["frames"][f.id];
    fj["car_boxes"] = c.car_boxes;
    fj["in_car_box_points"] = c.in_car_box;
    fj["in_car_box_car_percent"] = 100 * c.in_box_car_fraction();
    fj["away_points"] = c.away;
    fj["away_car_percent"] = 100 * c.away_car_fraction();
    total += c;
    ++frames;
  }
  if (frames == 0 && one_file)
    fail<InputError>("'{}' has no labelled frame '{}' (name the frame the cloud shows: --frame ID)",
                     o.kitti, one_id);
  if (frames == 0)
    fail<InputError>("no labelled frame of '{}' has a cloud in '{}'", o.kitti, o.clouds);
  fmt::print("{:<10} {:>9} {:>9} {:>8.1f} {:>9} {:>8.1f}\n", "all", total.car_boxes,
             total.in_car_box, 100 * total.in_box_car_fraction(), total.away,
             100 * total.away_car_fraction());
  j["in_car_box_car_percent"] = 100 * total.in_box_car_fraction();
  j["away_car_percent"] = 100 * total.away_car_fraction();
  j["in_car_box_points"] = total.in_car_box;
  j["away_points"] = total.away;
  if (!o.json_out.empty()) io::write_file_atomic(o.json_out, j.dump());
}

/// A percentage, or n/a when there is nothing to count.
std::string percent(std::size_t part, std::size_t whole, int digits) {
  return whole
             ? fmt::format("{:.{}f}", 100 * eval::NuScenesBoxCounts::fraction(part, whole), digits)
             : std::string("n/a");
}

void print_nuscenes_row(const std::string& id, const eval::NuScenesBoxCounts& c) {
  fmt::print("{:<8} {:>5} {:>7} {:>6} {:>5} {:>7} {:>6} {:>8} {:>7}\n", id, c.car_boxes,
             c.in_car_box, percent(c.in_car_box_car, c.in_car_box, 1), c.person_boxes,
             c.in_person_box, percent(c.in_person_box_person, c.in_person_box, 1), c.away,
             percent(c.away_car, c.away, 2));
}

void put_nuscenes_json(io::Json& j, const eval::NuScenesBoxCounts& c) {
  j["car_boxes"] = c.car_boxes;
  j["in_car_box_points"] = c.in_car_box;
  j["in_car_box_car_percent"] = 100 * c.in_car_box_car_fraction();
  j["pedestrian_boxes"] = c.person_boxes;
  j["in_pedestrian_box_points"] = c.in_person_box;
  j["in_pedestrian_box_person_percent"] = 100 * c.in_person_box_person_fraction();
  j["away_points"] = c.away;
  j["away_car_percent"] = 100 * c.away_car_fraction();
}

/// The nuScenes scene a run's clouds came from, as the run's metrics.json (beside clouds/) records
/// its data ("" when it does not say).
std::string scene_of_run(const fs::path& clouds) {
  fs::path dir = clouds.lexically_normal();
  if (dir.filename().empty()) dir = dir.parent_path();
  const fs::path metrics = dir.parent_path() / "metrics.json";
  if (!fs::exists(metrics)) return {};
  const std::string text = yaml::read_text_file(metrics);
  const std::regex re(R"(nuScenes \S+ (\S+) \(semfuse import nuscenes)");
  std::smatch m;
  return std::regex_search(text, m, re) ? m[1].str() : std::string();
}

/// --scene, else the scene the run recorded, else "" (the first); a --scene that contradicts the
/// run's record is an error.
std::string nuscenes_scene(const EvalOptions& o) {
  const std::string recorded = scene_of_run(o.clouds);
  if (!recorded.empty() && !o.scene.empty() && recorded != o.scene)
    fail<InputError>("--scene {}, but the clouds in '{}' are of {} (the run's metrics.json)",
                     o.scene, o.clouds, recorded);
  return o.scene.empty() ? recorded : o.scene;
}

/// Clouds of a run on `semfuse import nuscenes` output (clouds/<index>.ply = key frame <index> of
/// the scene) against the scene's sample_annotation boxes.
void eval_nuscenes(const EvalOptions& o) {
  const Taxonomy tax = io::default_taxonomy();
  const io::NuScenesScene scene = io::read_nuscenes(o.nuscenes, nuscenes_scene(o));
  if (!scene.has_annotations)
    fail<InputError>("nuScenes root '{}' has no sample_annotation.json: nothing to evaluate",
                     o.nuscenes);
  const fs::path mpath =
      o.mapping.empty() ? io::config_dir() / "mappings" / "nuscenes.yaml" : fs::path(o.mapping);
  const LabelMapping mapping = io::load_label_mapping(mpath, tax);
  eval::NuScenesBoxLabels classes;
  classes.car = tax.index_of("car");
  classes.person = tax.index_of("person");
  classes.margin_m = o.margin_m;
  const Pose T_E_L = scene.samples.front().lidar.T_E_S * io::nuscenes_T_N_L();
  fmt::print("nuScenes {} against {}\n", scene.name, o.clouds);
  fmt::print("{:<8} {:>5} {:>7} {:>6} {:>5} {:>7} {:>6} {:>8} {:>7}\n", "frame", "cars", "in-box",
             "car %", "peds", "in-box", "pers.%", "away", "car %");
  eval::NuScenesBoxCounts total;
  io::Json j;
  std::size_t frames = 0;
  for (std::size_t i = 0; i < scene.samples.size(); ++i) {
    const std::string id = fmt::format("{:06d}", i);
    const fs::path ply = fs::path(o.clouds) / (id + ".ply");
    if (!fs::exists(ply)) {
      fmt::print("{:<8} missing {}\n", id, ply.string());
      continue;
    }
    const io::LabelledPoints cloud = io::read_labelled_ply(ply);
    const auto& s = scene.samples[i];
    const auto c = eval::check_nuscenes_boxes(
        cloud.points, cloud.labels, s, io::map_box_classes(s.boxes, mapping), T_E_L, classes);
    print_nuscenes_row(id, c);
    put_nuscenes_json(j["frames"][id], c);
    total += c;
    ++frames;
  }
  if (frames == 0)
    fail<InputError>("no key frame of nuScenes scene '{}' has a cloud in '{}'", scene.name,
                     o.clouds);
  print_nuscenes_row("all", total);
  fmt::print(
      "in car boxes {} % car, in pedestrian boxes {} % person, false car {} % (points the "
      "cameras see > {} m from every box)\n",
      percent(total.in_car_box_car, total.in_car_box, 1),
      percent(total.in_person_box_person, total.in_person_box, 1),
      percent(total.away_car, total.away, 2), o.margin_m);
  put_nuscenes_json(j, total);
  j["scene"] = scene.name;
  if (!o.json_out.empty()) io::write_file_atomic(o.json_out, j.dump());
}

void eval_squeezeseg(const EvalOptions& o) {
  const Taxonomy tax = io::default_taxonomy();
  const config::ModelManifest m =
      config::load_model_manifest(o.model, io::resolve_models_root(o.models_root), tax);
  if (m.task != config::ModelTask::kLidarSegmentation) {
    throw UsageError(
        fmt::format("--model {}: task is '{}', --squeezeseg needs a lidar_segmentation "
                    "model",
                    o.model, config::task_name(m.task)));
  }
  cv::setNumThreads(1);
  perception::LidarSegmenterConfig cfg = m.lidar_segmenter;
  // SqueezeSeg's samples are KITTI raw HDL-64 scans.
  const LidarModel lidar = LidarModel::velodyne_hdl64();
  if (!m.lidar_projection_given) {
    cfg.projection =
        perception::projection_for_lidar(lidar, m.lidar_input_height, m.lidar_input_width);
  }
  (void)perception::require_lidar_geometry(lidar, cfg);
  perception::LidarSegmenter seg(cfg);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(o.squeezeseg)) {
    if (e.path().extension() == ".npy") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) fail<InputError>("no .npy SqueezeSeg samples in '{}'", o.squeezeseg);
  fmt::print("{} on SqueezeSeg samples (KITTI raw, front 90 deg, per point):\n", m.name);
  fmt::print("{:<28} {:>7} {:>9} {:>9} {:>14} {:>9}\n", "sample", "points", "car pts", "car IoU",
             "car+truck IoU", "ped. IoU");
  const auto ped = [](const perception::IouCounts& c) {
    return c.tp + c.fn == 0 ? std::string("n/a") : fmt::format("{:.1f}", 100 * c.iou());
  };
  perception::SqueezeSegScore total;
  io::Json j;
  for (const auto& f : files) {
    const perception::SqueezeSegSample s = perception::read_squeezeseg_sample(f);
    const std::vector<Label> labels = seg.segment(s.points).argmax();
    const perception::SqueezeSegScore sc = perception::score_squeezeseg(s, labels, tax);
    fmt::print("{:<28} {:>7} {:>9} {:>9.1f} {:>14.1f} {:>9}\n", s.name, sc.points,
               sc.car.tp + sc.car.fn, 100 * sc.car.iou(), 100 * sc.vehicle.iou(),
               ped(sc.pedestrian));
    j["samples"][s.name]["car_iou"] = 100 * sc.car.iou();
    j["samples"][s.name]["car_or_truck_iou"] = 100 * sc.vehicle.iou();
    j["samples"][s.name]["pedestrian_iou"] = 100 * sc.pedestrian.iou();
    total += sc;
  }
  fmt::print("{:<28} {:>7} {:>9} {:>9.1f} {:>14.1f} {:>9}\n", "all", total.points,
             total.car.tp + total.car.fn, 100 * total.car.iou(), 100 * total.vehicle.iou(),
             ped(total.pedestrian));
  j["model"] = m.name;
  j["car_iou"] = 100 * total.car.iou();
  j["car_or_truck_iou"] = 100 * total.vehicle.iou();
  j["pedestrian_iou"] = 100 * total.pedestrian.iou();
  if (!o.json_out.empty()) io::write_file_atomic(o.json_out, j.dump());
}

double get(const YAML::Node& n, std::initializer_list<const char*> path) {
  YAML::Node cur = YAML::Clone(n);
  for (const char* k : path) {
    if (!cur.IsMap() || !cur[k]) return std::nan("");
    cur = cur[k];
  }
  try {
    return cur.as<double>();
  } catch (const YAML::Exception&) {
    return std::nan("");
  }
}

void eval_metrics(const EvalOptions& o) {
  std::vector<YAML::Node> docs;
  for (const auto& m : o.metrics) docs.push_back(yaml::parse_yaml(yaml::read_text_file(m), m).root);
  const auto cell = [](double v) {
    return std::isfinite(v) ? fmt::format("{:8.1f}", v) : std::string("     n/a");
  };
  fmt::print("{:<28}", "mIoU %");
  for (const auto& m : o.metrics)
    fmt::print(" {:>24}", fs::path(m).parent_path().filename().string());
  fmt::print("\n");
  const std::vector<std::pair<std::string, std::vector<const char*>>> rows = {
      {"cloud lidar_only", {"cloud", "lidar_only", "miou"}},
      {"cloud lidar_only_fov", {"cloud", "lidar_only_fov", "miou"}},
      {"cloud fused", {"cloud", "fused", "miou"}},
      {"cloud fused_fov", {"cloud", "fused_fov", "miou"}},
      {"cloud image_overlay_fov", {"cloud", "image_overlay_fov", "miou"}},
      {"map infinite", {"map", "infinite", "miou"}},
      {"map window", {"map", "window", "miou"}},
      {"image raw", {"image", "raw", "miou"}},
      {"image fused", {"image", "fused", "miou"}}};
  for (const auto& [name, path] : rows) {
    fmt::print("{:<28}", name);
    for (const auto& d : docs) {
      double v = std::nan("");
      if (path.size() == 3) v = get(d, {path[0], path[1], path[2]});
      fmt::print(" {:>24}", cell(v));
    }
    fmt::print("\n");
  }
  for (const char* k : {"label_flip_rate_raw", "label_flip_rate_fused"}) {
    fmt::print("{:<28}", std::string(k) + " %");
    for (const auto& d : docs) fmt::print(" {:>24}", cell(100 * get(d, {"image", k})));
    fmt::print("\n");
  }
  fmt::print("{:<28}", "wall s");
  for (const auto& d : docs) fmt::print(" {:>24}", cell(get(d, {"timing", "wall_s"})));
  fmt::print("\n");
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto opt = std::make_shared<EvalOptions>();
  CLI::App* cmd = app.add_subcommand(
      "eval",
      "Evaluate outputs: KITTI clouds against label_2 boxes (--kitti, --clouds), or compare "
      "runs' metrics.json files (--metrics)");
  cmd->add_option("--kitti", opt->kitti, "KITTI object folder (velodyne/, calib/, label_2/)")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--clouds", opt->clouds,
                  "Folder with <frame>.ply from `semfuse run`, or one .ply (e.g. from "
                  "`semfuse segment-scan --ply`)")
      ->check(CLI::ExistingPath);
  cmd->add_option("--frame", opt->frame,
                  "With --clouds FILE.ply: the KITTI frame it shows (default: the file's name)");
  cmd->add_option("--squeezeseg", opt->squeezeseg,
                  "SqueezeSeg .npy samples: per-point car / pedestrian IoU of --model")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--model", opt->model, "LiDAR segmentation manifest for --squeezeseg")
      ->check(CLI::ExistingFile);
  cmd->add_option("--models-root", opt->models_root, "Folder with the model files");
  cmd->add_option("--nuscenes", opt->nuscenes,
                  "nuScenes root: --clouds of a run on its import against sample_annotation boxes")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--scene", opt->scene,
                  "With --nuscenes: the imported scene (default: the first)");
  cmd->add_option("--mapping", opt->mapping,
                  "With --nuscenes: category mapping (default configs/mappings/nuscenes.yaml)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--metrics", opt->metrics, "metrics.json files to compare")
      ->check(CLI::ExistingFile);
  cmd->add_option("--json", opt->json_out, "Write the KITTI box figures as JSON");
  cmd->add_option("--margin", opt->margin_m,
                  "Points farther than this outside every box count as 'away' (m)")
      ->check(CLI::Range(0.0, 10.0));
  cmd->callback([opt] {
    if (!opt->squeezeseg.empty()) {
      if (opt->model.empty()) throw UsageError("--squeezeseg needs --model");
      eval_squeezeseg(*opt);
    } else if (!opt->nuscenes.empty()) {
      if (opt->clouds.empty()) throw UsageError("--nuscenes needs --clouds");
      if (!opt->kitti.empty()) throw UsageError("give --kitti or --nuscenes, not both");
      eval_nuscenes(*opt);
    } else if (!opt->kitti.empty() || !opt->clouds.empty()) {
      if (opt->kitti.empty() || opt->clouds.empty()) {
        throw UsageError("--kitti and --clouds go together");
      }
      eval_kitti(*opt);
    } else if (!opt->metrics.empty()) {
      eval_metrics(*opt);
    } else {
      throw UsageError(
          "give --kitti DATA --clouds DIR, --nuscenes ROOT --clouds DIR, or --metrics FILE...");
    }
  });
}

}  // namespace semfuse::app
