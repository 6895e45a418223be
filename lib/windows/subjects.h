#pragma once

// Subjects of a motion corpus, by the "subjectN" token of a file name (LaFAN1's naming):
// training (--subjects) and the LaFAN1 benchmark select files with them.

#include <string>
#include <vector>

namespace silk {

// The N of a "subject<N>" token in a file name; tokens are separated by '_', '-', '.', ' ' or
// the ends (walk1_subject5.bvh -> 5, aiming1_subject1_walk.bvh -> 1). -1 if there is none.
int SubjectOfFileName(const std::string& file_name);

// "1-4" -> {1,2,3,4}; "1,3,5" and "1-2,5" also work; sorted, unique. Throws silk::Error, also
// for a list of more than kMaxSubjects subjects (a range is expanded: "1-2000000000" would
// need gigabytes; fuzz_options found "2-8208208" taking 0.8 s).
constexpr int kMaxSubjects = 10000;
std::vector<int> ParseSubjectList(const std::string& text);
std::string FormatSubjectList(const std::vector<int>& subjects);  // {1,2,3,4} -> "1-4"

}  // namespace silk
