#include "semfuse/io/sources.hpp"

namespace semfuse::io {

namespace {

class MemorySource final : public data::Source {
 public:
  MemorySource(std::shared_ptr<const std::vector<data::SourceMessage>> m,
               std::shared_ptr<const data::RigCalibration> c, Trajectory t, std::string d, bool gt,
               std::shared_ptr<const data::GtVoxelMap> map)
      : messages_(std::move(m)),
        calib_(std::move(c)),
        trajectory_(std::move(t)),
        description_(std::move(d)),
        gt_(gt),
        map_(std::move(map)) {}
  std::optional<data::SourceMessage> next() override {
    if (next_ >= messages_->size()) return std::nullopt;
    return (*messages_)[next_++];
  }
  std::shared_ptr<const data::RigCalibration> calibration() const override { return calib_; }
  const Trajectory& trajectory() const override { return trajectory_; }
  std::size_t size_hint() const override { return messages_->size(); }
  bool has_ground_truth() const override { return gt_; }
  const data::GtVoxelMap* gt_map() const override { return map_.get(); }
  std::string description() const override { return description_; }

 private:
  std::shared_ptr<const std::vector<data::SourceMessage>> messages_;
  std::shared_ptr<const data::RigCalibration> calib_;
  Trajectory trajectory_;
  std::string description_;
  bool gt_;
  std::shared_ptr<const data::GtVoxelMap> map_;
  std::size_t next_ = 0;
};

}  // namespace

std::unique_ptr<data::Source> make_memory_source(
    std::shared_ptr<const std::vector<data::SourceMessage>> m,
    std::shared_ptr<const data::RigCalibration> c, Trajectory t, std::string d, bool gt,
    std::shared_ptr<const data::GtVoxelMap> map) {
  return std::make_unique<MemorySource>(std::move(m), std::move(c), std::move(t), std::move(d), gt,
                                        std::move(map));
}

std::shared_ptr<const std::vector<data::SourceMessage>> read_all(data::Source& source) {
  auto v = std::make_shared<std::vector<data::SourceMessage>>();
  while (auto m = source.next()) v->push_back(std::move(*m));
  return v;
}

}  // namespace semfuse::io
