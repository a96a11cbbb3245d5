// The `stereo` subcommands. Each takes argv with argv[0] = the subcommand name, returns the exit
// status, and throws stereo::Error (exit 1) or cli::UsageError (exit 2) on mistakes.
#pragma once

namespace stereo::cli {

int RunMatch(int argc, char** argv);
int RunEval(int argc, char** argv);
int RunStages(int argc, char** argv);
int RunPresets(int argc, char** argv);
int RunViz(int argc, char** argv);
int RunBench(int argc, char** argv);
int RunBenchNn(int argc, char** argv);     // bench_nn_command.cc (built with nets/bench)
int RunBenchModel(int argc, char** argv);  // bench-nn --model
int RunComplexity(int argc, char** argv);
int RunAblate(int argc, char** argv);
int RunTrain(int argc, char** argv);   // train_command.cc (built with nets/train)
int RunExport(int argc, char** argv);

}  // namespace stereo::cli
