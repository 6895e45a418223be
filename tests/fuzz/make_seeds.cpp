// Writes the seed files of tests/fuzz/corpus/ that are not hand-written text: a tiny model
// file and a tiny resume file (the real tensor names, sizes d_model 4, 1 layer), and the
// feature streams of the BVH seeds. Run from the repository root:
//   build-fuzz/tests/fuzz/fuzz_make_seeds tests/fuzz/corpus

#include <cstdio>
#include <filesystem>
#include <string>

#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "lib/model/model_file.h"
#include "lib/util/error.h"

namespace fs = std::filesystem;

namespace {

silk::HostTensor Ramp(std::vector<int64_t> shape) {
  silk::HostTensor t;
  t.shape = std::move(shape);
  for (int64_t i = 0; i < t.element_count(); ++i) t.data.push_back(0.25f * (i % 7) - 0.5f);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_seeds CORPUS_DIR\n");
    return 2;
  }
  const fs::path corpus = argv[1];
  try {
    silk::ModelFile model;
    model.meta.config.preset = "custom";
    model.meta.config.d_model = 4, model.meta.config.layers = 1, model.meta.config.heads = 2,
    model.meta.config.d_ff = 8;
    model.meta.config.d_in = 3, model.meta.config.d_out = 2;
    model.meta.skeleton = {{"joints", {{{"name", "Hips"}, {"parent", -1}}}}};
    model.meta.feature_layout = {{"pelvis", 0}, {"forward_axis", "+Z"}, {"keypos", false}};
    model.meta.training_step = 3;
    model.meta.training_options = {{"window_offset", 0}};
    model.tensors["inp.weight"] = Ramp({4, 3});
    model.tensors["inp.bias"] = Ramp({4});
    model.tensors["layers.0.o.weight"] = Ramp({4, 4});
    model.tensors["layers.0.f1.weight"] = Ramp({8, 4});
    model.tensors["out.weight"] = Ramp({2, 4});
    model.tensors["out.bias"] = Ramp({2});
    model.tensors["rel.act.weight"] = Ramp({1});
    model.tensors[silk::kNormInputMean] = Ramp({3});
    model.tensors[silk::kNormInputStd] = Ramp({3});
    model.tensors[silk::kNormOutputMean] = Ramp({2});
    model.tensors[silk::kNormOutputStd] = Ramp({2});
    silk::SaveModelFile((corpus / "model_file" / "tiny.safetensors").string(), model);

    silk::ResumeFile resume;
    resume.step = 7;
    resume.state = {{"config", {{"d_model", 4}}}, {"rng", "1 2 3"}, {"sampler_epoch", 0}};
    resume.tensors["adam.m"] = Ramp({6});
    resume.tensors["adam.v"] = Ramp({6});
    resume.tensors["weights.out.bias"] = Ramp({2});
    resume.tensors["empty"] = Ramp({0});
    fs::create_directories(corpus / "resume_file");  // not in git: no resume file is committed
    silk::SaveResumeFile((corpus / "resume_file" / "tiny.resume").string(), resume);

    // The feature-stream seeds: one per BVH seed the reader accepts (the BVH corpus also keeps
    // fixed findings, which the reader now refuses).
    for (const auto& entry : fs::directory_iterator(corpus / "bvh")) {
      silk::Motion motion;
      try {
        motion = silk::ReadBvhFile(entry.path().string());
      } catch (const silk::Error&) {
        continue;
      }
      silk::FeatureClip clip;
      clip.header.skeleton = motion.skeleton;
      clip.header.frame_time = motion.frame_time;
      clip.header.rig.pelvis = 0;
      clip.poses = silk::PosesOf(motion, clip.header.rig);
      silk::WriteFeatureStreamFile(
          (corpus / "feature_stream" / (entry.path().stem().string() + ".feat")).string(), clip);
    }
  } catch (const silk::Error& e) {
    std::fprintf(stderr, "fuzz_make_seeds: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
