#include "mlr/live_model.h"

#include <stdexcept>
#include <utility>
#include <vector>

namespace mlr {

LiveModel::LiveModel(std::shared_ptr<const Model> model) : model_(std::move(model)) {
  if (!model_) throw std::invalid_argument("LiveModel: expected a model, got none");
}

LiveModel::Snapshot LiveModel::snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return {model_, generation_};
}

uint64_t LiveModel::generation() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return generation_;
}

std::string LiveModel::reads(const Model& model) {
  std::string out;
  for (const PreprocessPart& part : model.eigenspace().preprocess().parts()) {
    if (!out.empty()) out += ", ";
    out += part.channel.empty() ? "(one channel)" : part.channel;
    if (part.image) {
      out += " " + std::to_string(part.source_height) + "x" + std::to_string(part.source_width) + "x" +
             std::to_string(part.source_channels);
    } else {
      out += " " + std::to_string(part.size);
    }
  }
  return out;
}

uint64_t LiveModel::swap(std::shared_ptr<const Model> model) {
  if (!model) throw std::invalid_argument("LiveModel.swap: expected a model, got none");
  std::shared_ptr<const Model> previous;  // released after the lock, outside it
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string now = reads(*model_), next = reads(*model);
  if (now != next) {
    throw std::invalid_argument("LiveModel.swap: the new model reads " + next + ", the current one " + now +
                                "; a controller's observations fit one of them only");
  }
  previous = std::exchange(model_, std::move(model));
  return ++generation_;
}

LiveModel::Answer LiveModel::recognize(const Sample& observation) const {
  const Snapshot now = snapshot();
  const Preprocess& pre = now.model->eigenspace().preprocess();
  Answer answer;
  answer.model = now.model;
  answer.generation = now.generation;
  if (pre.outputs_uint8(observation)) {
    std::vector<uint8_t> x(static_cast<size_t>(pre.output_size()));
    pre.apply(observation, x.data());
    answer.recognition = now.model->recognizer().recognize(x.data(), static_cast<int64_t>(x.size()));
  } else {
    std::vector<float> x(static_cast<size_t>(pre.output_size()));
    pre.apply(observation, x.data());
    answer.recognition = now.model->recognizer().recognize(x.data(), static_cast<int64_t>(x.size()));
  }
  if (now.model->watch() && answer.recognition.reason == Reason::kMatch) {
    answer.verdict = now.model->watch()->judge(observation, answer.recognition.consensus);
  }
  return answer;
}

LiveModel::Answer LiveModel::recognize(const float* x, int64_t length) const {
  const Snapshot now = snapshot();
  return {now.model->recognizer().recognize(x, length), std::nullopt, now.model, now.generation};
}

LiveModel::Answer LiveModel::recognize(const uint8_t* x, int64_t length) const {
  const Snapshot now = snapshot();
  return {now.model->recognizer().recognize(x, length), std::nullopt, now.model, now.generation};
}

}  // namespace mlr
